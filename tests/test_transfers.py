"""What crosses between the host and Taichi-owned buffers.

On a GPU arch Taichi copies every numpy argument to the device and back at every launch, with two
stream synchronisations. In the Taichi-owned layout (``model.buffers``) only the transfer kernels
of ``kernels.buffers`` and Taichi's own ``from_numpy`` / ``to_numpy`` may take numpy arrays; the
parameter blocks go in as scalar arguments and the small results come back as return values.
Checked on the CPU, where the same layout runs (``base.backend.TAICHI_OWNED``).
"""

import numpy as np
import pytest

from taichi_fish.base import backend, launch
from taichi_fish.model import buffers
from taichi_fish.model.dynamics import Dynamics
from taichi_fish.model.simulation import SimState, Simulation
from taichi_fish.steering.gaits import SinusoidalGait
from taichi_fish.vortex_sums.summation import cauchy_sum, log_abs_sum, make_cauchy_sum

#: The kernels through which host arrays may meet Taichi-owned buffers: ours, and the ones
#: Taichi's ndarray ``from_numpy`` / ``to_numpy`` launch.
TRANSFERS = {"copy_vec2", "copy_1d", "copy_columns", "ext_arr_to_ndarray", "ext_arr_to_ndarray_matrix",
             "ndarray_to_ext_arr", "ndarray_matrix_to_ext_arr"}


def _watch_launches(monkeypatch, note) -> None:
    """Call ``note(kernel name, its arguments, the call's args)`` at every kernel launch,
    through the prepared launches (``base.launch.Launcher``'s fast path) and Taichi's own call
    alike."""
    from taichi.lang import kernel_impl

    prepared, public = launch.Launcher.__call__, kernel_impl.Kernel.__call__

    def prepared_call(self, *args):
        if self.fast:  # else Taichi's own call, below, sees it
            note(self._primal.func.__name__, self._primal.arguments, args)
        return prepared(self, *args)

    def public_call(self, *args, **kwargs):
        note(self.func.__name__, self.arguments, args)
        return public(self, *args, **kwargs)

    monkeypatch.setattr(launch.Launcher, "__call__", prepared_call)
    monkeypatch.setattr(kernel_impl.Kernel, "__call__", public_call)


@pytest.fixture
def numpy_arguments(monkeypatch):
    """Every kernel launch's name, and how many launches of it had a numpy array among their
    arguments."""
    seen: dict[str, int] = {}
    launched: set[str] = set()

    def note(name, arguments, args):
        launched.add(name)
        # an empty array is not copied (Taichi's launcher skips it; it has no empty ndarrays)
        if any(isinstance(a, np.ndarray) and a.size for a in args):
            seen[name] = seen.get(name, 0) + 1

    _watch_launches(monkeypatch, note)
    return seen, launched


def _refined_run(steps: int, fast: bool = False, refinement: str = "local",
                 merge: tuple[float, float] | None = None) -> Simulation:
    """Sheds every other step and a strong wake close to the body: locally refined steps,
    near-set evaluations and edge sums all run (``fast``: with the fast summation)."""
    dyn = Dynamics(cauchy_sum=make_cauchy_sum("fast", 1e-10) if fast else None)
    rng = np.random.default_rng(3)
    shape = dyn.shape(0.0)  # the start pose is theta = 0, z0 = 0: world frame = body frame
    Z = shape.F(shape.r_c * rng.uniform(1.005, 4.0, 40) * np.exp(1j * rng.uniform(0, 2 * np.pi, 40)))
    state = SimState(zeta_y=0.0, ctrl=np.zeros(0), Z=Z, gamma=rng.normal(0, 0.2, 40),
                     t_shed=np.zeros(40))
    sim = Simulation(dyn, SinusoidalGait(0.3, 20.0), dt=5e-3, shed_interval=1e-2, state=state,
                     refinement=refinement, merge=merge)
    for _ in range(steps):
        sim.step()
    return sim


def test_no_numpy_array_reaches_a_compute_kernel_on_taichi_owned_buffers(numpy_arguments,
                                                                          monkeypatch):
    seen, launched = numpy_arguments
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    sim = _refined_run(32)
    assert sim.n_local > 0 and sim.state.Z.size > 40  # refined steps and sheds happened
    compute = launched - TRANSFERS
    assert {"wake_geometry", "wake_velocity_direct", "wake_velocity_direct_subset", "edge_sum",
            "stage_first", "stage_last", "far_last", "wake_row_sums", "set_params",
            "read_results"} <= compute
    assert set(seen) <= TRANSFERS, {k: v for k, v in seen.items() if k not in TRANSFERS}


def test_the_fast_summation_chains_its_passes_on_device_buffers(numpy_arguments, monkeypatch):
    """As a GPU arch runs it (no serial loops): the tree is built and traversed on the host
    (numpy), its arrays go up once, and the passes take only device buffers."""
    seen, launched = numpy_arguments
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    monkeypatch.setattr(backend, "serial_loops", lambda: False)
    sim = _refined_run(8, fast=True)
    assert sim.state.Z.size > 40
    rng = np.random.default_rng(1)  # and sums big enough for every pass of the tree
    z = rng.normal(0, 1, 900) + 1j * rng.normal(0, 1, 900)
    cauchy_sum(z, z, z, method="fast")
    log_abs_sum(z[:500], z, z, method="fast")
    assert {"tree_p2m", "tree_m2m", "tree_m2l", "tree_l2l", "tree_eval", "wake_velocity"} <= launched
    assert not launched & {"tree_traverse_serial", "tree_classify", "tree_expand", "tree_group"}
    assert set(seen) <= TRANSFERS, {k: v for k, v in seen.items() if k not in TRANSFERS}


@pytest.mark.parametrize("same", [True, False])
def test_fast_sums_on_device_buffers_equal_the_numpy_layout(same, monkeypatch, rng):
    """The same kernels on the same inputs: the Taichi-owned layout's fast sums (Cauchy, and
    the log sum's two real-weight passes) are the numpy layout's bit for bit."""
    s = rng.normal(0, 1, 900) + 1j * rng.normal(0, 1, 900)
    t = s if same else rng.normal(0, 1, 700) + 1j * rng.normal(0, 1, 700)
    w = rng.normal(0, 1, 900) + 1j * rng.normal(0, 1, 900)
    ref = [cauchy_sum(t, s, w, method="fast"), log_abs_sum(t, s, w, method="fast")]
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    got = [cauchy_sum(t, s, w, method="fast"), log_abs_sum(t, s, w, method="fast")]
    for a, b in zip(ref, got, strict=True):
        assert np.array_equal(a, b)


def test_the_numpy_layout_passes_numpy_arrays(numpy_arguments):
    """The check above can fail: on the CPU layout the same run hands numpy arrays to the
    compute kernels (which there use them in place)."""
    seen, _ = numpy_arguments
    _refined_run(4)
    assert {"wake_geometry", "wake_velocity_direct", "stage_first"} <= set(seen)


@pytest.mark.parametrize("owned", [False, True])
def test_params_and_results_carry_their_values(owned):
    from taichi_fish.kernels.buffers import copy_1d

    p = buffers.Params(5, owned)
    r = buffers.Results(3, owned)
    for k in range(3):
        p.values[:] = np.arange(5) * (k + 1.5) - 0.25
        arg = p.sync()
        assert (arg is p.values) is not owned
        copy_1d(arg, 3, r.arg, 0)  # a kernel writes the result block from the parameter block
        got = r.read()
        assert (got is r.arg) is not owned
        assert np.array_equal(np.asarray(got)[:3], p.values[:3])


def test_launcher_returns_what_the_public_call_returns(rng):
    from taichi_fish.base.launch import Launcher
    from taichi_fish.kernels.buffers import BLOCK, read_results, wake_row_sums

    host = rng.normal(0, 1, (8, 3 * BLOCK))
    wake = buffers.empty(host.shape, True)
    wake.from_numpy(host)
    partial = buffers.empty((3, 4), True)
    sums = Launcher(wake_row_sums)
    assert sums.fast
    for n in (BLOCK + 3, 2 * BLOCK):
        ref = wake_row_sums(wake, 5, n, partial).to_numpy()
        assert np.array_equal(np.array(sums(wake, 5, n, partial)), ref)
    src = buffers.empty((2,), True)
    src.from_numpy(np.array([1.5, -2.0]))
    read = Launcher(read_results)
    assert read(src) == (1.5, -2.0, 0.0, 0.0)  # shorter than 4: zeros
    read.fast = sums.fast = False  # what a GPU arch gets: Taichi's own call, the same values
    assert read(src) == (1.5, -2.0, 0.0, 0.0)
    assert np.array_equal(np.array(sums(wake, 5, n, partial)), ref)


def test_oversized_blocks_are_refused():
    from taichi_fish.kernels.buffers import PARAMS_MAX, RESULTS_MAX

    with pytest.raises(ValueError, match="at most"):
        buffers.Params(PARAMS_MAX + 1, True)
    with pytest.raises(ValueError, match="at most"):
        buffers.Results(RESULTS_MAX + 1, True)


def test_off_the_cpu_no_loop_runs_serially_and_results_are_the_same(monkeypatch):
    """A GPU runs a serial loop on one thread: with ``backend.serial_loops`` False (as off the
    CPU) no launch asks for ``serial``, and the tree build runs on the host (numpy). The fast
    sums are the serial ones bit for bit; the run agrees to rounding only, since the direct
    kernel's parallel instance differs from its serial one in the last bits (as on the CPU
    above SERIAL_BELOW_PAIRS; the subset kernel's two instances agree)."""
    z = np.random.default_rng(2).normal(0, 1, 3000) * (1 + 1j)
    z = z + np.random.default_rng(4).normal(0, 1, 3000) * 1j
    ref = (_refined_run(32), cauchy_sum(z, z, z, method="fast"),
           log_abs_sum(z[:900], z, z, method="fast"))
    monkeypatch.setattr(backend, "serial_loops", lambda: False)
    serial, names = [], set()

    def watch(name, arguments, args):
        names.add(name)
        for a, v in zip(arguments, args, strict=False):
            if a.name == "serial" and v is True:
                serial.append(name)

    _watch_launches(monkeypatch, watch)
    got = (_refined_run(32), cauchy_sum(z, z, z, method="fast"),
           log_abs_sum(z[:900], z, z, method="fast"))
    assert not serial, sorted(set(serial))
    assert {"wake_geometry", "stage_first", "tree_m2m", "tree_eval"} <= names
    assert not names & {"tree_traverse_serial", "tree_group", "tree_classify", "tree_expand",
                        "edge_sum"}
    assert "edge_sum_blocks" in names
    assert ref[0].n_local == got[0].n_local > 0
    assert np.abs(ref[0].state.Z - got[0].state.Z).max() < 1e-10
    assert abs(ref[0].state.theta - got[0].state.theta) < 1e-12
    assert np.array_equal(ref[1], got[1]) and np.array_equal(ref[2], got[2])


@pytest.mark.parametrize("owned", [False, True])
def test_a_shed_reads_the_step_end_positions_where_they_are(owned, monkeypatch):
    """After an unrefined step the positions are still in the stepper's end buffer: the shed's
    edge sum reads them there (no copy, no upload), with the same bits as staging them."""
    from taichi_fish.model.wake_stepper import WakeStepper

    monkeypatch.setattr(backend, "TAICHI_OWNED", owned)
    staged = []
    stage = Dynamics._staged

    def counting_stage(self, Z, held=None):
        if held is None:  # copied in, not read where it is
            staged.append(Z.shape[0])
        return stage(self, Z, held)

    monkeypatch.setattr(Dynamics, "_staged", counting_stage)
    held = _refined_run(32)
    n_held = len(staged)
    monkeypatch.setattr(WakeStepper, "holding", lambda self, Z: None)  # always stage them
    again = _refined_run(32)
    assert held.state.n_shed == again.state.n_shed == 16
    assert len(staged) - n_held == 16 > 4 * n_held  # most sheds found their positions held
    assert np.array_equal(held.state.Z, again.state.Z) and np.array_equal(held.state.gamma,
                                                                            again.state.gamma)
    assert held.state.theta == again.state.theta and held.state.z0 == again.state.z0


@pytest.mark.parametrize("refinement, merge", [("local", None), ("full", None),
                                               ("local", (0.5, 1.0))])
def test_positions_stay_on_the_device_between_steps(refinement, merge, monkeypatch):
    """Taichi-owned: a step's end positions stay in the stepper's end buffer (SimState.hold);
    the shed reads them there, the next step copies them on the device and uploads only the
    shed vortex, and they come down only when read (a refined step's start, a merge, the
    end). The same bits as reading them into the host after every step."""
    from taichi_fish.model.simulation import SimState

    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    moved = {"up": 0, "down": 0}
    load, to_complex = buffers.load, buffers.to_complex

    def counting_load(dst, src, n, at=0):
        moved["up"] += n
        return load(dst, src, n, at)

    def counting_to_complex(src, n):
        moved["down"] += n
        return to_complex(src, n)

    monkeypatch.setattr(buffers, "load", counting_load)
    monkeypatch.setattr(buffers, "to_complex", counting_to_complex)
    kept = _refined_run(32, refinement=refinement, merge=merge)
    kept_moved = dict(moved)
    assert kept.state.held is not None and kept.state.held.on_device
    with monkeypatch.context() as m:  # every step's end positions read into the host
        m.setattr(SimState, "hold", lambda self, held: setattr(self, "Z", held.host().copy()))
        moved.update(up=0, down=0)
        read = _refined_run(32, refinement=refinement, merge=merge)
    assert read.state.held is None
    assert kept.n_refined == read.n_refined > 0 and kept.state.n_shed == 16
    assert kept.n_merged == read.n_merged and (merge is None or kept.n_merged > 0)
    assert np.array_equal(kept.state.Z, read.state.Z) and kept.state.theta == read.state.theta
    assert kept.state.z0 == read.state.z0 and np.array_equal(kept.state.gamma, read.state.gamma)
    # ~20 unrefined steps x 40-56 positions neither read nor uploaded again
    assert moved["down"] - kept_moved["down"] > 10 * 40
    assert moved["up"] - kept_moved["up"] > 10 * 40


def test_held_positions_are_read_before_their_buffer_is_written_again(monkeypatch):
    """A state saved with held positions (a retried step restores one) keeps its values: the
    stepper reads them into the host before it writes their end buffer again, two steps on,
    and leaves them on the device until then. A pickled or deep-copied state carries them as a
    host array."""
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    sim = _refined_run(0)
    sim.shed_every = 0  # no sheds: every step ends in stage_last
    sim.step()
    saved = sim.state.copy()
    held = saved.held
    values = buffers.to_complex(held.buffer, held.n_held)  # read without materializing
    sim.step()
    assert held.on_device and sim.state.held.buffer is not held.buffer
    sim.step()
    assert not held.on_device and sim.state.held.buffer is not None
    assert np.array_equal(saved.Z, values) and not saved.Z.flags.writeable
    assert saved.n_vortices == values.size == sim.state.n_vortices
    import copy
    import pickle

    for other in (pickle.loads(pickle.dumps(sim.state)), copy.deepcopy(sim.state)):
        assert other.held is None and np.array_equal(other.Z, sim.state.Z)
        assert other.theta == sim.state.theta and np.array_equal(other.gamma, sim.state.gamma)
    assert sim.state.held.on_device  # still held by the original


def test_launcher_returns_a_float_and_refuses_other_return_types():
    import taichi as ti

    from taichi_fish.base.launch import Launcher

    @ti.kernel
    def half(x: ti.f64) -> ti.f64:
        return 0.5 * x

    @ti.kernel
    def count(n: ti.i32) -> ti.i32:
        return n + 1

    assert Launcher(half)(3.0) == 1.5
    with pytest.raises(TypeError, match="unsupported return type"):
        Launcher(count)(2)


def test_the_loads_series_on_device_buffers(numpy_arguments, monkeypatch, rng):
    """The loads' circle series in the Taichi-owned layout: its arrays go up once and the
    result comes down, no numpy argument, the same bits as the numpy layout."""
    from taichi_fish.model import loads

    m = 37
    vortices = (1.3 + rng.random(m)) * np.exp(2j * np.pi * rng.random(m))
    g, h = rng.normal(0, 1, m), rng.normal(0, 1, m) + 1j * rng.normal(0, 1, m)
    terms = rng.integers(3, 30, m).astype(np.int32)
    seen, launched = numpy_arguments
    ref = loads._series(vortices, g, h, terms, 1.0)
    assert "circle_series" in seen  # the numpy layout's launch, seen: the check can fail
    seen.clear()
    launched.clear()
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    got = loads._series(vortices, g, h, terms, 1.0)
    assert "circle_series" in launched and "circle_series" not in seen
    for a, b in zip(ref, got, strict=True):
        assert np.array_equal(a, b) and np.abs(a).max() > 0


def test_the_blocked_edge_sum_agrees_with_the_serial_one(monkeypatch, rng):
    """Off the CPU the trailing edge's pair sum runs in parallel blocks of sources
    (kernels.wake.edge_sum_blocks): the serial sum to rounding, and the same bits on a rerun."""
    n = 1500  # several blocks and a partial one
    dyn = Dynamics()
    system = dyn.system(0.2)
    zeta = system.shape.r_c * rng.uniform(1.01, 5.0, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    Z, gamma = system.shape.F(zeta), rng.normal(0, 0.1, n)
    ref = dyn.edge_sums(system, 0.0, 0j, Z, gamma, system.shape.zeta_te)
    monkeypatch.setattr(backend, "serial_loops", lambda: False)
    blocked = Dynamics()
    got = blocked.edge_sums(system, 0.0, 0j, Z, gamma, system.shape.zeta_te)
    again = blocked.edge_sums(system, 0.0, 0j, Z, gamma, system.shape.zeta_te)
    assert got == again and got[:2] == ref[:2]  # the impulse sums are not blocked
    assert abs(got[2] - ref[2]) <= 1e-13 * abs(ref[2])  # measured: 4e-16 relative


def test_a_shed_uploads_only_the_new_strength(monkeypatch, rng):
    """Taichi-owned strengths: after a shed (the old array and one more) one value goes up;
    after any other change (a removal) all of them; the device copy is the host's either way."""
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    dyn = Dynamics()
    dyn._buffers(64)
    rows = []
    load_array = buffers.load_array

    def counting(dst, src, n, at=0):
        rows.append(n)
        return load_array(dst, src, n, at)

    monkeypatch.setattr(buffers, "load_array", counting)
    gamma = rng.normal(0, 1, 40)
    shed = np.append(gamma, 0.5)
    # first upload, a shed, the same array again, a removal
    for g in (gamma, shed, shed, np.delete(shed, 7)):
        dev = dyn._stage_gamma(g)
        assert np.array_equal(dev.to_numpy()[:g.size], g)
    assert rows == [40, 1, 40]


def test_a_whole_run_on_held_positions(monkeypatch, tmp_path):
    """Taichi-owned, through the runner: snapshots, checkpoints and the final outputs read the
    held positions (the run goes on from the device copy), and the run ends where the numpy
    layout's does, to rounding (the impulse sums' order differs)."""
    from taichi_fish.flow.snapshots import snapshot_files
    from taichi_fish.running import checkpoint
    from taichi_fish.running.config import resolve
    from taichi_fish.running.runner import build, execute

    cfg = resolve({"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
                   "controller": {"noise_std": 2.0, "seed": 3},
                   "output": {"checkpoint_every": 0.03, "snapshot_every": 0.05},
                   "run": {"t_end": 0.1}})
    ref = tmp_path / "numpy"
    assert execute(build(cfg), ref, progress=False, plot=False) == 0
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    out = tmp_path / "owned"
    sim = build(cfg)
    assert execute(sim, out, progress=False, plot=False) == 0
    assert sim.dyn.owned and sim.state.held is not None  # held to the end, read for the outputs
    a, b = np.load(ref / "wake.npz"), np.load(out / "wake.npz")
    assert a["x"].size == b["x"].size == sim.state.n_vortices > 10
    assert np.abs(a["x"] - b["x"]).max() < 1e-10 and np.abs(a["y"] - b["y"]).max() < 1e-10
    assert np.abs(a["gamma"] - b["gamma"]).max() < 1e-12
    assert len(snapshot_files(out)) == len(snapshot_files(ref)) == 3
    ck = checkpoint.load(out / checkpoint.NAME)
    assert ck["step"] == 100 and np.array_equal(ck["Z"], sim.state.Z)


@pytest.mark.parametrize("owned", [False, True])
def test_a_vortex_put_on_the_body_is_removed_from_held_positions(owned, monkeypatch):
    """A state whose positions were held and are then replaced (the SimState contract: a new
    array, not an edit in place) with one vortex on the body: the next step removes it, and
    the steps after hold their positions again. In the owned layout the held host copy is
    read-only, so an edit in place fails loudly instead of going unseen."""
    monkeypatch.setattr(backend, "TAICHI_OWNED", owned)
    sim = _refined_run(6)
    s = sim.state
    assert (s.held is not None) == owned
    if owned:
        with pytest.raises(ValueError, match="read-only"):
            s.Z[0] = 0j
    shape = sim.dyn.system(s.zeta_y).shape
    Z = s.Z.copy()
    Z[0] = s.z0 + np.exp(1j * s.theta) * shape.F(shape.r_c * (1 + 1e-7) * 1j)
    n, removed, shed = s.n_vortices, s.n_removed, s.n_shed
    s.Z = Z
    sim.step()
    s = sim.state
    assert s.n_removed == removed + 1 and s.n_vortices == n - 1 + (s.n_shed - shed)
    for _ in range(3):
        sim.step()
    assert np.isfinite(sim.state.Z).all() and (sim.state.held is not None) == owned
