"""The step loop every scheme shares (solvers/stepping.py), on a toy scheme whose attempts
follow a script: rejections make no record, a failure and the step cap leave the run
incomplete, a target completes it, checkpoints restore the same continuation."""

import copy
from types import SimpleNamespace

import pytest

from ldpm_implicit.solvers.path import PathResult, PathSettings, Peak, StepRecord
from ldpm_implicit.solvers.stepping import SchemeStop, loop_state, restore, run_steps


class Toy:
    """A softening bar: the force rises by 1 a step to 10, then falls by 1; ``script`` says
    which attempts are rejected ('r') or end the path ('x')."""

    LOOP = ("step", "force", "records", "track", "tries", "state")

    def __init__(self, script: str = "", max_steps: int = 100):
        self.system = SimpleNamespace(state="virgin")
        self.script, self.max_steps = script, max_steps
        self.step, self.force, self.records, self.tries = 0, 0.0, [], 0
        self.track, self.q = Peak(), None

    def attempt(self):
        what = self.script[self.tries] if self.tries < len(self.script) else "a"
        self.tries += 1
        if what == "x":
            raise SchemeStop(f"step {self.step + 1}: no way on")
        return None if what == "r" else self.force + (1.0 if self.step < 10 else -1.0)

    def commit(self, force):
        self.step += 1
        self.force = force
        self.system.state = f"after step {self.step}"
        return StepRecord(step=self.step, force=force, displacement=0.1 * self.step, gauge=0.0,
                          external_work=0, internal_work=0, elastic_energy=0,
                          dissipated_tension=0, dissipated_compression=0, iterations=1,
                          control="toy", step_length=1.0)

    def next_length(self, rec):
        return None          # the loop keeps the peak (self.track)

    def result(self, stop, complete, wall):
        return PathResult(self.records, stop, [], self.step, 0, wall, None, complete=complete)


SETTINGS = PathSettings(stop_post_peak=0.5, max_axial_strain=1.0)


def test_rejections_make_no_record_and_a_target_completes():
    res = run_steps(Toy("rrar"), SETTINGS, 100.0, 1.0)
    assert res.complete and "post-peak target" in res.stop_reason
    forces = [r.force for r in res.records]
    assert forces[:10] == [float(k) for k in range(1, 11)] and forces[-1] == 5.0
    assert [r.step for r in res.records] == list(range(1, len(forces) + 1))
    # the loop's peak bookkeeping: the largest force, passed once 2 % below it
    toy = Toy()
    run_steps(toy, SETTINGS, 100.0, 1.0)
    assert toy.track.peak == 10.0 and toy.track.passed


@pytest.mark.parametrize("script,max_steps,reason", [("aax", 100, "step 3: no way on"),
                                                     ("", 4, "maximum number of steps (4)")])
def test_a_failure_and_the_step_cap_leave_the_run_incomplete(script, max_steps, reason):
    res = run_steps(Toy(script, max_steps), SETTINGS, 100.0, 1.0)
    assert not res.complete and res.stop_reason.startswith(reason)
    assert len(res.records) == (2 if script else 4)


def test_the_wall_time_is_checked_before_every_attempt():
    res = run_steps(Toy("r" * 1000), PathSettings(max_wall_time=1e-12), 1.0, 1.0)
    assert not res.complete and "wall-time" in res.stop_reason and res.records == []


def test_a_checkpoint_restores_the_same_continuation():
    saved = []                     # as a checkpoint pickles it: a copy at that step
    whole = run_steps(Toy("ar"), SETTINGS, 100.0, 1.0,
                      on_checkpoint=lambda loop: saved.append(copy.deepcopy(loop)))
    assert len(saved) == len(whole.records) - 1         # after each step but the last
    at = saved[6]
    assert at["state"] == "after step 7" and set(at) == set(Toy.LOOP)
    toy = Toy("ar")
    restore(toy, at)
    assert loop_state(toy)["state"] == "after step 7"
    resumed = run_steps(toy, SETTINGS, 100.0, 1.0)
    assert [r.force for r in resumed.records] == [r.force for r in whole.records]
