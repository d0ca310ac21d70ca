"""experiments/throughput/manual_sac_update.py: the hand-derived SAC update is SAC._update's."""

from __future__ import annotations

import pytest

from experiments.throughput.manual_sac_update import weight_diff


@pytest.mark.parametrize("discount", [None, 0.99**5])
def test_the_manual_update_lands_on_sac_updates_weights(discount) -> None:
    """Also for n-step transitions, whose targets discount by the batch's γ^m, not cfg.gamma."""
    diff, auto, _ = weight_diff(bf16=False, discount=discount)
    assert diff < 1e-5
    expected = auto.cfg.gamma if discount is None else discount
    assert auto.buffer.sample(4, auto.generator).discount.tolist() == pytest.approx([expected] * 4)
