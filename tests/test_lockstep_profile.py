"""tools/lockstep_profile.py: the stage table from the two processes' timestamps."""

from __future__ import annotations

import numpy as np
import pytest

from tools.lockstep_profile import STAGES, stage_table


def test_stages_are_the_step_split_at_its_boundaries() -> None:
    # Synthetic steps of 300 us: publish 0-80, the last frame at 100, the autopilot handles
    # 120-200, the SITL sees the answer at 220, the ESC model until 230, the plant 230-255,
    # the next publish at 300. Every stage is that difference, and the stages add up to the
    # step. The autopilot rows are found by time, so a missing answer (step 2 here) drops out.
    n = 5
    p0 = np.arange(n) * 300e-6
    sitl = np.column_stack([p0, p0 + 80e-6, p0 + 220e-6, p0 + 230e-6, p0 + 255e-6])
    steps = [k for k in range(n) if k != 2]
    ap = np.array([(p0[k] + 100e-6, p0[k] + 120e-6, p0[k] + 200e-6) for k in steps])
    table = {label: (med, mean) for label, med, mean in stage_table(sitl, ap)}
    expected = [25, 45, 80, 20, 20, 80, 20, 10]  # in the order of STAGES
    for (label, _, _), us in zip(STAGES, expected, strict=True):
        assert table[label][0] == pytest.approx(us, abs=1e-6)
    assert sum(expected) == 300
    assert table["step (navigation sample to the next)"][0] == pytest.approx(300, abs=1e-6)
