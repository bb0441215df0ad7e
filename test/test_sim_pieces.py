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


"""The simulator's fail-soft log and result file as classes of their own, without a node."""

import json

from ccoc_ros.closed_loop.result_file import ResultFile
from ccoc_ros.errors import WriterError
from ccoc_ros.logs.failsoft import FailSoftLog
from ccoc_ros.ros.common import RELIABLE
from geometry_msgs.msg import Vector3Stamped
import pytest
from support.disk import Disk


class Lines:
    """Collects what a class says, by level."""

    def __init__(self):
        self.error, self.info, self.changes = [], [], 0

    def log(self):
        return FailSoftLog(self.error.append, self.info.append, changed=self.changed)

    def changed(self):
        self.changes += 1


def _fly(log, steps):
    for k in range(steps):
        log.write('/sim/cmd_applied', Vector3Stamped(), sim_time=60.0 * k)
        log.keep_step()


def test_a_log_with_room_keeps_every_step_and_closes_once(tmp_path):
    said = Lines()
    log = said.log()
    assert log.open(tmp_path / 'log.mcap', [('/sim/cmd_applied', Vector3Stamped, RELIABLE)],
                    {'scenario': 'paper_gamma'})
    assert log.active and log.status('idle') == (False, 'logging: 0 steps kept')
    _fly(log, 3)
    assert log.close() is True and log.close() is None            # safe twice
    assert log.status('idle') == (False, 'log closed: 3 steps kept') and said.changes == 1
    assert log.record() == {'file': str(tmp_path / 'log.mcap'), 'error': None, 'steps': 3}
    assert said.error == [] and said.info[-1] == f'log closed: {tmp_path / "log.mcap"}'


def test_a_full_disk_is_one_error_and_keeps_the_steps_flushed_before(tmp_path, monkeypatch):
    from ccoc_ros.logs import writer as writer_module
    disk = Disk(None)
    monkeypatch.setattr(writer_module, 'os', disk)
    said = Lines()
    log = said.log()
    assert log.open(tmp_path / 'log.mcap', [('/sim/cmd_applied', Vector3Stamped, RELIABLE)], {})
    _fly(log, 2)
    disk.room = 0                                       # the disk fills
    _fly(log, 2)
    assert not log.active and log.steps == 2 and said.changes == 1
    assert len(said.error) == 1 and 'No space left on device' in said.error[0]
    assert 'it holds the first 2 steps' in said.error[0]
    assert log.write('/sim/cmd_applied', Vector3Stamped()) is False     # no log: nothing
    assert log.close() is None and log.error in said.error[0]
    failed, message = log.status('idle')
    assert failed and message == f'logging failed: {log.error}; 2 steps kept'


def test_a_full_disk_from_the_start_holds_no_step_and_a_misuse_raises(tmp_path, monkeypatch):
    from ccoc_ros.logs import writer as writer_module
    monkeypatch.setattr(writer_module, 'os', Disk(0))
    said = Lines()
    log = said.log()
    assert not log.open(tmp_path / 'log.mcap', [], {})
    assert 'it holds no step' in said.error[0] and log.record()['steps'] == 0
    monkeypatch.undo()
    (tmp_path / 'taken.mcap').write_text('')
    with pytest.raises(WriterError, match='exists'):                # a configuration error
        said.log().open(tmp_path / 'taken.mcap', [], {})
    log = said.log()
    assert log.open(tmp_path / 'other.mcap', [], {})
    with pytest.raises(WriterError):                                # an unregistered topic
        log.write('/nowhere', Vector3Stamped())
    log.close()


def test_the_result_file_is_replaced_whole_and_a_failed_write_is_said_once(tmp_path):
    errors, infos = [], []
    blocked = tmp_path / 'file'
    blocked.write_text('')
    results = ResultFile(blocked / 'result.json', errors.append, infos.append)
    log = {'file': None, 'error': None, 'steps': 0}
    assert not results.write('paper_gamma', [], log) and not results.write('paper_gamma', [], log)
    assert len(errors) == 1 and 'exit with status 1' in errors[0] and results.exit_status == 1
    blocked.unlink()                                    # the way is free: written after all
    unfinished = ResultFile.unfinished(0, 4, 2, False, [{'step': 0}, {'step': 1}])
    assert results.write('paper_gamma', [], log, unfinished)
    assert results.exit_status == 0 and infos == [f'result file {results.path} written after all']
    cut_short = {'episode': 0, 'seed': 4, 'steps': 2, 'per_step': [{'step': 0}, {'step': 1}]}
    assert json.loads(results.path.read_text()) == {
        'scenario': 'paper_gamma', 'episodes': [], 'log': log, 'unfinished': cut_short}
    assert not list(results.path.parent.glob('*.tmp'))
    assert ResultFile.unfinished(0, 4, 0, False, []) is None      # nothing flown yet
    assert ResultFile.unfinished(0, 4, 5, True, []) is None       # flown to its end
    assert not ResultFile('', errors.append, infos.append).write('x', [], log)   # no file


def test_the_result_file_serialises_each_episode_once_as_json_would_and_writes_when_due(
        tmp_path):
    import time
    results = ResultFile(tmp_path / 'result.json', print, print)
    log = {'file': 'runs/x', 'error': None, 'steps': 3}
    episodes = []
    assert results.due()                                # nothing written yet
    for k in range(4):
        episodes.append({'episode': k, 'per_step': [{'step': j, 'x': [0.5 * j, None]}
                                                    for j in range(k)], 'success': k % 2 == 0})
        unfinished = {'episode': k + 1, 'steps': 1} if k == 2 else None
        assert results.write('paper_gamma', episodes, log, unfinished)
        record = {'scenario': 'paper_gamma', 'episodes': episodes, 'log': log}
        if unfinished:
            record['unfinished'] = unfinished
        # the same text json.dumps(record, indent=1) writes, only each episode's part is cached
        assert results.path.read_text() == json.dumps(record, indent=1)
    other = [dict(episodes[0]), *episodes[1:]]          # another first record: not reused
    other[0]['success'] = 'changed'
    results.write('paper_gamma', other, log)
    assert json.loads(results.path.read_text())['episodes'] == other
    results.write('paper_gamma', [], log)
    assert json.loads(results.path.read_text())['episodes'] == []
    # Right after a write the next is not due; it is once 20 times the write's time passed.
    results.write('paper_gamma', episodes, log)
    assert not results.due()
    time.sleep(20.0 * results._took + 0.01)
    assert results.due()
