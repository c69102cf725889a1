"""scripts/window_prompt_precision.py: the share of a prompt's top-k windows (by cosine) that do its task."""

import numpy as np

from scripts.window_prompt_precision import prompt_precision


def test_precision_is_the_share_of_the_top_k_windows_that_do_the_prompts_task():
    # 6 windows in 2-d: three along x (the drawer's), three along y; k = 2
    keys = np.array([[1.0, 0.0], [0.9, 0.1], [0.8, 0.3], [0.0, 1.0], [0.1, 0.9], [0.3, 0.8]])
    successes = {
        "close_drawer": np.array([1, 0, 1, 0, 0, 0], bool),
        "push_cup_forward": np.array([0, 0, 0, 1, 1, 0], bool),
        "turn_faucet_right": np.zeros(6, bool),
    }
    prompts = [
        ("close_drawer", np.array([2.0, 0.0])),  # top 2: windows 0, 1 -> 1 of 2
        ("close_drawer", np.array([0.0, 1.0])),  # top 2: windows 3, 4 -> 0 of 2
        ("push_cup_forward", np.array([0.05, 1.0])),  # top 2: windows 3, 4 -> 2 of 2
    ]
    out = prompt_precision(keys, successes, prompts, k=2)
    assert out["close_drawer"]["per_prompt"] == [0.5, 0.0]
    assert out["close_drawer"]["precision"] == 0.25 and out["close_drawer"]["base_rate"] == 2 / 6
    assert out["push_cup_forward"]["precision"] == 1.0 and out["push_cup_forward"]["lift"] == 3.0
    assert "turn_faucet_right" not in out  # no prompt of it
