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
``ccoc`` in the test process: a refusal's status, output and CPU time, with no new interpreter.

The console script is ``sys.exit(main())``: what ``main`` returns and prints is what the command
exits with and prints. A fresh interpreter costs ~2.5 s of CPU (the imports); the tests that
check the entry point itself, or what a library logs to the process's stderr (dask's client),
run it that way (``support.campaigns.cli``), the others here.
"""

import contextlib
import io
import subprocess
import time

from ccoc_ros.tools.cli import main


def cli_here(*args):
    """
    Run ``ccoc`` with ``args`` in this process.

    Parameters
    ----------
    *args
        The command line after ``ccoc`` (made strings).

    Returns
    -------
    tuple
        ``(status, stdout, stderr, cpu)``: the exit status (argparse's too), what was printed,
        and the CPU seconds of this process the command took.

    """
    out, err = io.StringIO(), io.StringIO()
    start = time.process_time()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main([str(a) for a in args])
        except SystemExit as exc:                 # argparse refuses this way
            status = exc.code
    return status, out.getvalue(), err.getvalue(), time.process_time() - start


def cli_run(*args):
    """
    Run ``ccoc`` with ``args`` in this process, as :func:`subprocess.run` reports a command.

    Parameters
    ----------
    *args
        The command line after ``ccoc`` (made strings).

    Returns
    -------
    subprocess.CompletedProcess
        ``returncode``, ``stdout`` and ``stderr`` (text) of the command.

    """
    status, out, err, _ = cli_here(*args)
    return subprocess.CompletedProcess(['ccoc', *map(str, args)], status, out, err)
