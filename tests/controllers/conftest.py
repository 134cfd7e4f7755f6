import pytest

import dqadmittance

from .loop import CONTRACT_OPTIONS, run_loop


@pytest.fixture(scope="session")
def arm():
    """LWR4+ with 0.1 kg m² armature per joint, known to controller and plant alike."""
    return dqadmittance.lwr4(armature=0.1)


@pytest.fixture(scope="session")
def converged_runs(arm):
    """One 30 s free-motion run per controller on the ideal plant (shared by several tests):
    the paper's three and TAC without D̄ (the ablation)."""
    return {name: run_loop(arm, name, **CONTRACT_OPTIONS) for name in ("tidfl", "tpid", "tac", "tac_nodbar")}
