"""The CNN family: config-described members, the paper's bounds, bundles, metrics and calibration."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import torch

from graspkit.nn.bundle import build_model, load_bundle, make_config, save_bundle
from graspkit.verify.evaluate import calibrate_threshold, evaluate_scores, roc_auc
from graspkit.verify.model import ARCHITECTURE, count_parameters


@pytest.mark.parametrize("filters, pooling", [([32, 64], ["max", "avg"]), ([256, 32, 96, 64, 32],
                                                                           ["none", "max", "none", "avg", "max"])])
def test_members_build_from_config_with_the_counted_parameters(filters, pooling):
    hp = {"in_channels": 3, "height": 24, "width": 32, "filters": filters, "pooling": pooling, "dense_units": 30,
          "dropout": 0.3}
    m = build_model(ARCHITECTURE, **hp).eval()
    assert sum(p.numel() for p in m.parameters()) == count_parameters(3, 24, 32, filters, pooling, 30)
    assert m(torch.zeros(2, 3, 24, 32)).shape == (2,)
    convs = [l for l in m.features if isinstance(l, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == filters and all(c.kernel_size == (3, 3) and c.padding == (1, 1)
                                                              for c in convs)


@pytest.mark.parametrize("bad", [dict(filters=[32]), dict(filters=[32] * 6, pooling=["max"] * 6),
                                 dict(filters=[48, 32]), dict(pooling=["max", "min"]), dict(dense_units=1005),
                                 dict(dense_units=5), dict(dropout=0.6), dict(dropout=0.25)])
def test_members_outside_the_paper_space_are_refused(bad):
    hp = {"filters": [32, 64], "pooling": ["max", "max"], "dense_units": 100, "dropout": 0.2} | bad
    if "filters" in bad and "pooling" not in bad:
        hp["pooling"] = ["max"] * len(hp["filters"])
    with pytest.raises(ValueError):
        build_model(ARCHITECTURE, height=16, width=16, **hp)


def test_the_pool_head_reads_a_change_alike_wherever_it_lies():
    """Global average + max pooling: a blob moved by a multiple of the network's stride (16, four
    2x2 poolings), far from the borders, gives the same logit; the paper's flatten head does not."""
    hp = {"in_channels": 3, "height": 128, "width": 160, "filters": [32, 32, 64, 32], "pooling": ["avg", "max", "avg", "max"],
          "dense_units": 20, "dropout": 0.0}
    torch.manual_seed(0)
    pool = build_model(ARCHITECTURE, head="pool", **hp).eval()
    flat = build_model(ARCHITECTURE, **hp).eval()
    assert sum(p.numel() for p in pool.parameters()) == count_parameters(3, 128, 160, hp["filters"], hp["pooling"], 20,
                                                                         "pool")
    a, b = torch.zeros(1, 3, 128, 160), torch.zeros(1, 3, 128, 160)
    blob = torch.randn(3, 6, 7)
    a[0, :, 48:54, 48:55] = blob
    b[0, :, 64:70, 80:87] = blob  # 16 rows and 32 columns further
    with torch.no_grad():
        assert pool(a).item() == pytest.approx(pool(b).item(), abs=1e-5)
        assert abs(flat(a).item() - flat(b).item()) > 1e-4
    with pytest.raises(ValueError, match="head"):
        build_model(ARCHITECTURE, head="attention", **hp)


def test_bundle_round_trip_gives_identical_outputs(tmp_path):
    hp = {"in_channels": 3, "height": 16, "width": 24, "filters": [32, 32], "pooling": ["avg", "none"],
          "dense_units": 20, "dropout": 0.0}
    m = build_model(ARCHITECTURE, **hp).eval()
    save_bundle(tmp_path, m, make_config(ARCHITECTURE, hp), "card")
    b = load_bundle(tmp_path)
    x = torch.randn(3, 3, 16, 24)
    with torch.no_grad():
        assert torch.equal(m(x), b.model(x))


def test_auc_matches_pairwise_definition():
    rng = np.random.default_rng(0)
    s = np.round(rng.random(60), 1)  # with ties
    y = rng.random(60) < 0.4
    pairs = [(1.0 if a > b else 0.5 if a == b else 0.0) for a, b in itertools.product(s[y], s[~y])]
    assert roc_auc(s, y) == pytest.approx(np.mean(pairs))


def test_metrics_on_a_hand_computed_case():
    s = np.array([0.1, 0.2, 0.6, 0.3, 0.8, 0.9, 0.4])
    y = np.array([0, 0, 0, 1, 1, 1, 0])
    m = evaluate_scores(s, y, 0.5, ["success", "success", "success+arm_after", "shifted", "dropped", "dropped", "success"])
    assert m["confusion"]["matrix"] == [[3, 1], [1, 2]]
    assert m["fn_rate"] == pytest.approx(1 / 3) and m["fp_rate"] == pytest.approx(1 / 4)
    assert m["accuracy_success"] == pytest.approx(3 / 4) and m["accuracy_failure"] == pytest.approx(2 / 3)
    assert m["per_mode"]["shifted"]["false_negatives"] == 1 and m["per_mode"]["with arm_after"]["false_positives"] == 1
    assert not m["criteria_met"]


def test_threshold_calibration_meets_criteria_when_separable_and_says_so_when_not():
    rng = np.random.default_rng(0)
    neg, pos = rng.uniform(0.0, 0.4, 300), rng.uniform(0.6, 1.0, 100)
    s, y = np.r_[neg, pos], np.r_[np.zeros(300), np.ones(100)]
    c = calibrate_threshold(s, y)
    assert c.met and neg.max() < c.threshold <= pos.min() and c.fn_rate == 0 and c.fp_rate == 0
    s2 = np.r_[rng.uniform(0, 0.7, 300), rng.uniform(0.3, 1.0, 100)]
    c2 = calibrate_threshold(s2, y)
    assert not c2.met
    fn = np.mean(s2[100 * 0 + 300:] < c2.threshold)
    fp = np.mean(s2[:300] >= c2.threshold)
    assert (fn, fp) == pytest.approx((c2.fn_rate, c2.fp_rate))


def test_hparams_files_take_the_optional_head_and_refuse_a_bad_one_by_name(tmp_path):
    from graspkit.io.errors import DataFormatError
    from graspkit.verify.search import read_hparams

    base = {"filters": [32, 64], "pooling": ["max", "max"], "dense_units": 100, "dropout": 0.2}
    assert read_hparams(json.dumps(base)) == base  # no head: the paper's flatten, and no key added
    assert read_hparams(json.dumps(base | {"head": "pool"}))["head"] == "pool"
    f = tmp_path / "hp.json"
    f.write_text(json.dumps(base | {"head": "global"}))
    with pytest.raises(DataFormatError, match="head"):
        read_hparams(str(f))
    with pytest.raises(DataFormatError, match="'filter'"):
        read_hparams(json.dumps({"filter": [32, 64]} | {k: v for k, v in base.items() if k != "filters"}))
