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


"""
Many processes of one program without paying its imports in each: fork after importing once.

The fault tests that fly a simulator (or run a log writer) once per fill level of a disk start
dozens of processes; each new interpreter spends about a second importing rclpy, numpy and
scipy before its first write. A helper that imports the program once and forks a child per case
gives each case a process of its own all the same (its own pid, file descriptors, exit status,
ROS context and kill), only without the imports. The parent must not have started threads or
a ROS context before it forks (the helpers here do neither).
"""

import os
import signal
import sys
import time
import traceback


def spawn(run, argv, out, env=None):
    """
    Fork a child that runs ``run(argv)`` with stdout and stderr on the file ``out``.

    Parameters
    ----------
    run : callable
        The program: takes the command line, returns its exit status (or raises SystemExit).
    argv : list of str
        Its command line (also set as ``sys.argv``).
    out : str or Path
        The file both streams of the child go to (created or truncated).
    env : dict, optional
        Variables set in the child's environment before ``run`` starts.

    Returns
    -------
    int
        The child's pid.

    """
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        return pid
    status = 1
    try:
        fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
        os.environ.update(env or {})
        sys.argv = list(argv)
        status = run(list(argv))
        status = 0 if status is None else status
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


def wait(pid, timeout):
    """
    Wait for a child from :func:`spawn`; SIGKILL it past ``timeout`` seconds.

    Parameters
    ----------
    pid : int
        The child.
    timeout : float
        Seconds it may take.

    Returns
    -------
    int or str
        Its exit status (negative: the signal that ended it), or ``'timeout'``.

    """
    end = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() > end:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return 'timeout'
        time.sleep(0.02)
