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
The plants (issue 26): CWH is the model, Basilisk a world we did not write.

Every figure is checked against references that share no code with the package or Basilisk
(``support/relative_motion.py``): the exact nonlinear relative motion of a circular chief, and
two point masses (with J2) in inertial coordinates. On seeded sets of initial states at GEO,
from the paper's 11 m to kilometres, and on eccentric, inclined and J2 orbits.
"""

from dataclasses import replace

from ccoc_ros import load_scenario
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.scenario_file import config_dir
from ccoc_ros.plants import make_plant, PlantKind
from ccoc_ros.plants.base import impulse_gains, impulse_reading
from ccoc_ros.plants.basilisk import chief_state, task_period
from ccoc_ros.yaml_reader import load_yaml_file
import numpy as np
import pytest
from support.relative_motion import energy_and_momentum, hill_nonlinear, inertial_pair

#: One ulp of a GEO coordinate (4.2e7 m), m: the round-off floor of inertial propagation.
ULP_GEO = float(np.spacing(4.2164e7))


def _scenario(**dynamics):
    cfg = dict(load_yaml_file(config_dir() / 'scenarios' / 'paper_beta.yaml'))
    cfg['dynamics'] = {**cfg['dynamics'], **dynamics}
    return load_scenario(cfg)


def _fly(sc, x0, seed, plant, spread=0.02):
    """Fly random inputs from ``x0``: the states and the impulses the plant applied."""
    sim = Simulator(sc, seed, plant=plant)
    sim.reset(x0)
    rng = np.random.default_rng(seed + 1000)
    nominal = impulse_reading(sc)
    dvs, xis = [], []
    while not sim.done:
        rec = sim.make_step(rng.uniform(-spread, spread, sc.m))
        dvs.append(impulse_gains(nominal, rec.b) * rec.applied)
        xis.append(rec.xi)
    return sim.result().states, np.array(dvs), np.array(xis)


def _linearisation_bound(sc, rho_max):
    """
    Bound CWH's position error over the episode: ``4.5 n^2 rho^2 t^2 / R``.

    The neglected second-order gravity gradient is ``3 mu / (2 R^4)`` times a vector of size
    at most ``6 |rho|^2`` (``|5 c^2 - 1| + 2 |c| <= 6``, ``c`` the cosine between rho and the
    radial), i.e. ``9 n^2 |rho|^2 / R``; integrated twice over ``t`` (``n t << 1``: no growth
    of the error by the dynamics to first order), ``4.5 n^2 rho^2 t^2 / R``.
    """
    n2 = sc.orbit.mu / sc.orbit.radius ** 3
    t = sc.horizon * sc.period
    return 4.5 * n2 * rho_max ** 2 * t ** 2 / sc.orbit.radius


GEO_STATES = {'paper': [11.0, -4.0, 6.0, 0.0, 0.0, 0.0],
              '100 m': [60.0, -80.0, 30.0, 0.01, -0.005, 0.0],
              'km': [1000.0, -4000.0, 2000.0, 0.0, 0.0, 0.0]}


@pytest.mark.parametrize('name', GEO_STATES)
def test_at_geo_basilisk_is_the_nonlinear_truth_and_cwh_is_off_by_its_linearisation(beta, name):
    x0 = np.array(GEO_STATES[name])
    mu, radius = beta.orbit.mu, beta.orbit.radius
    spread = np.array([0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3]) * max(1.0, np.linalg.norm(x0) / 13)
    for seed in range(3):       # the state itself, then two dispersed about it
        x0_s = x0 + (np.random.default_rng(seed).uniform(-1, 1, 6) * spread if seed else 0.0)
        bsk, dvs, xis = _fly(beta, x0_s, seed, 'basilisk')
        cwh, dvs_c, xis_c = _fly(beta, x0_s, seed, 'cwh')
        np.testing.assert_array_equal(xis, xis_c)            # the same draws of B(k)
        np.testing.assert_array_equal(dvs, dvs_c)
        truth = hill_nonlinear(mu, radius, x0_s, dvs, beta.period)
        rho = float(np.max(np.linalg.norm(truth[:, :3], axis=1)))
        # Basilisk: the truth to the round-off of 4.2e7 m coordinates (5 steps, a few ulp each)
        assert np.max(np.abs(bsk[:, :3] - truth[:, :3])) <= 10 * ULP_GEO
        assert np.max(np.abs(bsk[:, 3:] - truth[:, 3:])) <= 1e-10
        # CWH: within the derived linearisation bound (and the bound is not vacuous)
        error = float(np.max(np.abs(cwh[:, :3] - truth[:, :3])))
        assert error <= _linearisation_bound(beta, rho)
        assert np.max(np.abs(bsk - cwh)[:, :3]) <= _linearisation_bound(beta, rho) + 10 * ULP_GEO
    if name == 'km':        # kilometres: the linear model's error is visible, Basilisk's is not
        assert error > 1e3 * 10 * ULP_GEO


@pytest.mark.parametrize('orbit', [
    {'eccentricity': 0.01},
    {'j2': 1.08262668e-3, 'equatorial_radius': 6378136.3, 'inclination': 30.0},
    {'mu': 3.986004418e14, 'gravitational_constant': None, 'central_mass': None,
     'radius': 7.0e6, 'eccentricity': 0.05, 'inclination': 51.6, 'j2': 1.08262668e-3,
     'equatorial_radius': 6378136.3}], ids=['geo-e0.01', 'geo-j2', 'leo-e0.05-j2'])
def test_on_eccentric_and_j2_orbits_basilisk_is_the_two_body_truth_and_cwh_departs(orbit):
    dyn = {k: v for k, v in orbit.items() if v is not None}
    cfg = dict(load_yaml_file(config_dir() / 'scenarios' / 'paper_beta.yaml'))
    cfg['dynamics'] = {**{k: v for k, v in cfg['dynamics'].items() if k not in orbit}, **dyn}
    sc = load_scenario(cfg)
    o = sc.orbit
    bsk, dvs, _ = _fly(sc, sc.x0, 3, 'basilisk')
    cwh, _, _ = _fly(sc, sc.x0, 3, 'cwh')
    ref = inertial_pair(o.mu, o.j2, o.equatorial_radius, chief_state(sc), sc.x0, dvs,
                        sc.period)
    assert np.max(np.abs(bsk[:, :3] - ref[:, :3])) <= 10 * ULP_GEO
    departs = float(np.max(np.abs(bsk[:, :3] - cwh[:, :3])))
    assert departs > 1e-7                             # visible: above the round-off by far
    assert abs(departs - np.max(np.abs(ref[:, :3] - cwh[:, :3]))) <= 10 * ULP_GEO


def test_the_chief_keeps_its_energy_and_angular_momentum_over_a_day():
    """The chief alone for 24 h (1440 periods): the integrator's drift of its invariants."""
    for dyn in ({}, {'j2': 1.08262668e-3, 'equatorial_radius': 6378136.3, 'inclination': 30.0}):
        sc = _scenario(**dyn)
        plant = make_plant('basilisk', sc)
        plant.reset(sc.x0)
        o = sc.orbit
        e0, h0 = energy_and_momentum(o.mu, o.j2, o.equatorial_radius, chief_state(sc))
        b, u = impulse_reading(sc), np.zeros(3)
        for k in range(1440):
            plant.advance(k, sc.x0, b, u, None)
        e1, h1 = energy_and_momentum(o.mu, o.j2, o.equatorial_radius, plant.truth().chief)
        assert abs(e1 / e0 - 1.0) < 1e-9 and abs(h1 / h0 - 1.0) < 1e-9


def test_the_integration_step_divides_the_period():
    assert task_period(60.0) == (60_000_000_000, 10_000_000_000)
    assert task_period(7.0) == (7_000_000_000, 7_000_000_000)
    assert task_period(25.0) == (25_000_000_000, 6_250_000_000)
    assert task_period(0.5) == (500_000_000, 500_000_000)
    assert make_plant('basilisk', load_scenario('paper_beta')).integration_step == 10.0


def test_half_the_step_changes_nothing_at_the_paper_scale(beta, monkeypatch):
    """RK4 at 10 s against 5 s: the integration error is below the round-off at GEO."""
    from ccoc_ros.plants import basilisk
    ten, _, _ = _fly(beta, beta.x0, 5, 'basilisk')
    monkeypatch.setattr(basilisk, 'MAX_STEP', 5.0)
    five, _, _ = _fly(beta, beta.x0, 5, 'basilisk')
    assert np.max(np.abs(ten[:, :3] - five[:, :3])) <= 10 * ULP_GEO


def test_process_noise_reaches_the_basilisk_deputy(beta):
    noisy = replace(beta, noise_cov=np.repeat((np.eye(6) * 1e-4)[None], beta.horizon, 0))
    bsk, _, _ = _fly(noisy, noisy.x0, 2, 'basilisk')
    cwh, _, _ = _fly(noisy, noisy.x0, 2, 'cwh')
    assert np.max(np.abs(bsk - cwh)) < 1e-7            # the same noise, the same flight
    clean, _, _ = _fly(beta, beta.x0, 2, 'cwh')
    assert np.max(np.abs(cwh - clean)) > 1e-3          # and the noise was there


@pytest.mark.parametrize('change,field', [
    ({'scenario': 'paper_gamma'}, 'random_model'),
    ({'input': 'zoh'}, 'dynamics.input'),
    ({'linear': True}, 'dynamics.model'),
])
def test_scenarios_without_the_impulse_reading_are_refused_naming_the_field(change, field):
    if 'scenario' in change:
        sc = load_scenario(change['scenario'])
    elif 'linear' in change:
        beta = load_scenario('paper_beta')
        sc = replace(beta, orbit=None, input_model=None)
    else:
        sc = _scenario(**change)
    with pytest.raises(ConfigError) as err:
        make_plant('basilisk', sc)
    assert err.value.field == field and '\n' not in str(err.value)
    make_plant('cwh', sc)                              # the model flies anything


@pytest.mark.parametrize('key,value', [
    ('eccentricity', 1.2), ('eccentricity', -0.1), ('eccentricity', 'round'),
    ('inclination', 200.0), ('j2', 0.5), ('j2', float('nan')),
    ('equatorial_radius', -1.0)])
def test_bad_orbit_keys_name_the_field(key, value):
    with pytest.raises(ConfigError) as err:
        _scenario(**{key: value})
    assert err.value.field == f'dynamics.{key}'


def test_j2_needs_the_equatorial_radius_and_a_perigee_outside_the_body():
    with pytest.raises(ConfigError, match='equatorial_radius'):
        _scenario(j2=1e-3)
    with pytest.raises(ConfigError) as err:
        _scenario(eccentricity=0.85, j2=1e-3, equatorial_radius=6.4e6 * 2)
    assert err.value.field == 'dynamics.eccentricity'


def test_unknown_plant_is_refused():
    with pytest.raises(ConfigError) as err:
        Simulator(load_scenario('paper_beta'), 0, plant='mujoco')
    assert err.value.field == 'plant' and 'cwh or basilisk' in str(err.value)


def test_cwh_plant_is_the_model_bit_for_bit(beta):
    """The default plant: x(k+1) = A x + B u, exactly as before the plants existed."""
    sim = Simulator(beta, 4)
    assert sim.plant.kind is PlantKind.CWH
    rec = sim.make_step(np.array([0.01, -0.02, 0.005]))
    np.testing.assert_array_equal(rec.next_state, beta.a[0] @ beta.x0 + rec.b @ rec.applied)
    assert sim.truth() is None


def test_a_basilisk_episode_over_dds_logs_the_inertial_truth(tmp_path):
    """
    Fly two node processes over DDS, the deputy on Basilisk; rosbags reads the log back.

    The logged truth, read in the chief's Hill frame by the independent ``to_hill``, is the
    state ``/deputy/odom`` published (to the round-off), the chief stays on its circle, and
    the replayed run's one-step residual against CWH is the plant's departure from the model.
    """
    pytest.importorskip('rclpy')
    import os

    from ccoc_ros.tools.demo import run_demo
    from ccoc_ros.tools.report import load_run
    from rosbags.highlevel import AnyReader
    from support.relative_motion import to_hill
    summary = run_demo('paper_beta', tmp_path, quiet=True, plant='basilisk',
                       domain=int(os.environ['ROS_DOMAIN_ID']))
    assert summary['plant'] == 'basilisk' and summary['steps'] == 5
    assert summary['success'] and summary['all_certified']
    assert summary['exit_codes'] == {'sim': 0, 'planner': 0}
    truth, odom = [], []
    with AnyReader([tmp_path / 'log.mcap']) as reader:
        for c, t, raw in reader.messages():
            if c.topic == '/sim/inertial_truth':
                msg = reader.deserialize(raw, c.msgtype)
                assert [d.label for d in msg.layout.dim] == ['chief,deputy', 'x,y,z,vx,vy,vz']
                truth.append((t, np.asarray(msg.data).reshape(2, 6)))
            elif c.topic in ('/deputy/odom', '/sim/final_state'):
                msg = reader.deserialize(raw, c.msgtype)
                p, v = msg.pose.pose.position, msg.twist.twist.linear
                odom.append((t, np.array([p.x, p.y, p.z, v.x, v.y, v.z])))
    assert len(truth) == 6 and len(odom) == 6           # x(0) .. x(5), each once
    sc = load_scenario('paper_beta')
    for (_, both), (_, state) in zip(sorted(truth, key=lambda p: p[0]),
                                     sorted(odom, key=lambda p: p[0])):
        assert np.max(np.abs(to_hill(both[0], both[1])[:3] - state[:3])) <= 10 * ULP_GEO
        assert abs(np.linalg.norm(both[0][:3]) - sc.orbit.radius) < 1e-3
    run = load_run(tmp_path / 'log.mcap')
    assert 0.0 < run.audit_error <= 10 * ULP_GEO + _linearisation_bound(sc, 15.0)


def test_a_basilisk_plant_reaches_for_no_network_and_spawns_nothing():
    """Built and flown in a fresh interpreter under an audit hook: no socket, no shell."""
    import subprocess
    import sys
    code = """
import sys
seen = []
def hook(event, args):
    if event.startswith(('socket.', 'os.system', 'subprocess.Popen', 'urllib.Request')):
        seen.append(event)
sys.addaudithook(hook)
import numpy as np
from ccoc_ros import load_scenario
from ccoc_ros.closed_loop.simulator import Simulator
sim = Simulator(load_scenario('paper_beta'), 0, plant='basilisk')
while not sim.done:
    sim.make_step(np.zeros(3))
print(sorted(set(seen)), 'requests' in sys.modules, 'pooch' in sys.modules)
"""
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, env={**__import__('os').environ, 'MPLBACKEND': 'Agg'})
    assert run.returncode == 0, run.stderr
    assert run.stdout.split('\n')[-2] == '[] False False'


def test_the_environment_is_consistent_with_basilisk_pins():
    """``pip check``: bsk 2.12.1's pins (tqdm, matplotlib, pillow) met without --no-deps."""
    import subprocess
    import sys
    run = subprocess.run([sys.executable, '-m', 'pip', 'check'], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr


def test_closed_loop_on_basilisk_is_the_model_at_geo_and_breaks_where_the_model_is_wrong():
    """
    Seeded small versions of the campaign figures (doc/results.md).

    Dispersed paper_beta, VP: the same episodes succeed on both plants, at the same fuel to
    1e-6 (the worlds agree to ~1e-8 m). leo_beta_eccentric: the certified planner keeps its
    promise on its own model and breaks on the orbit flown (CWH is ~1.4 cm a step off in x).
    """
    from ccoc_ros.closed_loop.dispersion import Dispersion
    from ccoc_ros.closed_loop.episode import closed_loop
    spread = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    beta = load_scenario('paper_beta')
    cwh = closed_loop(beta, episodes=30, dispersion=spread, plant='cwh')
    bsk = closed_loop(beta, episodes=30, dispersion=spread, plant='basilisk')
    assert bsk.plant == 'basilisk' and bsk.satisfaction == cwh.satisfaction
    assert abs(bsk.mean_cost / cwh.mean_cost - 1.0) < 1e-6
    assert bsk.step_time_ms['median'] > cwh.step_time_ms['median']
    leo = load_scenario('leo_beta_eccentric')
    cwh = closed_loop(leo, episodes=40, dispersion=spread, plant='cwh')
    bsk = closed_loop(leo, episodes=40, dispersion=spread, plant='basilisk')
    assert cwh.satisfaction >= 0.9 and cwh.ci_low > 1.0 - leo.alpha - 0.1
    assert bsk.satisfaction <= 0.4 and bsk.ci_high < 1.0 - leo.alpha
