# Copyright 2026 ccoc_ros developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""Node processes for the tests: started with parameters, signalled, read line by line."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[2]


def start(module, *params, remaps=(), **kw):
    args = [sys.executable, '-m', f'ccoc_ros.ros.{module}', '--ros-args']
    for p in params:
        args += ['-p', p]
    for rule in remaps:
        args += ['-r', rule]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=ROOT, **kw)


def stop(proc, sig=signal.SIGINT):
    """Send ``sig`` and return the exit status (killing the process if it hangs)."""
    try:
        proc.send_signal(sig)
        return proc.wait(20)
    finally:
        if proc.poll() is None:
            proc.kill()


def wait_for_line(proc, text, timeout=60.0):
    try:
        return _wait_for_line(proc, text, timeout)
    except AssertionError:
        proc.kill()                     # never leave a node running behind a failed test
        raise


def _wait_for_line(proc, text, timeout):
    end = time.monotonic() + timeout
    seen = []
    os.set_blocking(proc.stdout.fileno(), False)
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if line:
            seen.append(line)
            if text in line:
                return seen
        elif proc.poll() is not None:
            break
        else:
            time.sleep(0.02)
    raise AssertionError(f'{text!r} not seen; output:\n' + ''.join(seen))
