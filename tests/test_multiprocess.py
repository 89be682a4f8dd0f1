"""Two JAX processes on this machine, joined by `jax.distributed.initialize`: every process of a
multi-process sweep or Monte Carlo run returns the whole result, equal to one process's."""

import os
import socket
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import ascent_jax as aj

GRID = dict(coast1_s=[0.0, 120.0, 214.0], stage1=["1A", "1D", "1E"], stage2=["2B", "2F"],
            stage3=["3C", "3E"])
STUDY_B = ([272.3286432953248, 256.2533361994807, 279.9937199588445],
           [220.30767975317565, 625.6046081598739, 119.95316425361928],
           [138.63762859837982, 130.64503510344122])

WORKER = textwrap.dedent("""
    import sys
    import jax
    # CPU collectives between processes (the gather of the results) go through gloo.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=sys.argv[1], num_processes=2,
                               process_id=int(sys.argv[2]))
    import numpy as np
    import ascent_jax as aj
    assert jax.process_count() == 2 and len(jax.devices()) == 2, jax.devices()
    s = aj.sweep(**{grid!r}, chunk_size=16)
    d = aj.Design(*{design!r})
    m = aj.monte_carlo(d, n=600, seed=3, chunk_size=256)
    np.savez(sys.argv[3], sweep_status=s.status, sweep_ends=s.phase_end.to_array(),
             sweep_peak=s.max_alt_km, mc_status=m.flight.status,
             mc_ends=m.flight.phase_end.to_array(), mc_inserted=m.inserted,
             mc_isp1=m.samples["isp1_s"], devices=len(jax.devices()))
""")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_processes_return_the_whole_result(tmp_path):
    script = tmp_path / "worker.py"
    script.write_text(WORKER.format(grid=GRID, design=STUDY_B))
    address = f"localhost:{free_port()}"
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)  # one device per process
    procs = [subprocess.Popen([sys.executable, str(script), address, str(i),
                               str(tmp_path / f"p{i}.npz")], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for i in (0, 1)]
    for p in procs:
        out, _ = p.communicate(timeout=600)
        assert p.returncode == 0, out[-3000:]
    one_sweep = aj.sweep(**GRID, chunk_size=16)
    one_mc = aj.monte_carlo(aj.Design(*STUDY_B), n=600, seed=3, chunk_size=256)
    for i in (0, 1):
        got = np.load(tmp_path / f"p{i}.npz")
        assert int(got["devices"]) == 2
        np.testing.assert_array_equal(got["sweep_status"], one_sweep.status)
        np.testing.assert_array_equal(got["mc_status"], one_mc.flight.status)
        np.testing.assert_array_equal(got["mc_isp1"], one_mc.samples["isp1_s"])
        np.testing.assert_array_equal(got["mc_inserted"], one_mc.inserted)
        # The stated bound across device layouts: 1e-9 relative.
        for key, want in (("sweep_ends", one_sweep.phase_end.to_array()),
                          ("mc_ends", one_mc.flight.phase_end.to_array())):
            rel = np.abs(got[key] - want) / np.maximum(np.abs(want), 1e-300)
            assert rel.max() < 1e-9, (key, rel.max())
        np.testing.assert_allclose(got["sweep_peak"], one_sweep.max_alt_km, rtol=1e-9)
