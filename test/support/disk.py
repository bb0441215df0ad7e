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
A disk that fills up, for real writes: the ``os`` module as the MCAP writer sees it.

And the real thing: :func:`tmpfs_or_skip`, whether a tiny tmpfs can be mounted in a private
mount namespace here (the tests that fill one skip with the reason otherwise).
"""

import errno
import os
import shutil
import subprocess

import pytest


def tmpfs_or_skip(tmp_path):
    """Skip unless root can mount a one-page tmpfs in a private mount namespace (unshare -m)."""
    if os.geteuid() != 0:
        pytest.skip('needs root: a tmpfs is mounted in a private mount namespace')
    if shutil.which('unshare') is None:
        pytest.skip('needs unshare (util-linux) for a private mount namespace')
    probe = tmp_path / 'probe'
    probe.mkdir()
    run = subprocess.run(['unshare', '-m', '--', 'sh', '-c',
                          f'mount -t tmpfs -o size=4096 tmpfs {probe} && umount {probe}'],
                         capture_output=True, text=True, timeout=60)
    if run.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs in a private mount namespace: {run.stderr.strip()}')


class Disk:
    """The ``os`` module as the writer sees it, on a disk with ``room`` bytes free."""

    def __init__(self, room=None, fsync_error=None):
        self.room, self.fsync_error = room, fsync_error

    def __getattr__(self, name):
        return getattr(os, name)

    def write(self, fd, data):
        if self.room is None:
            return os.write(fd, data)
        if self.room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = os.write(fd, bytes(data[:self.room]))        # a short write, as the kernel's
        self.room -= n
        return n

    def fsync(self, fd):
        if self.fsync_error is not None:
            raise OSError(self.fsync_error, os.strerror(self.fsync_error))
        return os.fsync(fd)
