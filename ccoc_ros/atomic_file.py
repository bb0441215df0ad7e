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
Replace a file so that a reader sees the old one or the new one, never half of either.

:func:`replace_file` writes the new text beside the old file, syncs it to the disk, renames it
over the old one and syncs the folder (the rename itself survives a power loss). Used by the
campaign store's tables and the split log's ``metadata.yaml``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable


def replace_file(path: Path, write: Callable[[Path], object], tmp: Path) -> None:
    """
    Write ``path`` anew through a temporary file: ``write(tmp)``, fsync, rename, fsync the folder.

    Parameters
    ----------
    path : Path
        The file to replace (or create).
    write : callable
        Writes the new content to the path it is given.
    tmp : Path
        The temporary file, on the same filesystem (removed when anything fails).

    Raises
    ------
    OSError
        As the system raises it (a full disk, say); ``path`` is then left as it was.

    """
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
