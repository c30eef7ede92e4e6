"""The model card (``card.md``) of a trained verifier: data, split, metrics, the command that made it."""

from __future__ import annotations

from pathlib import Path


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.2f} %"


def model_card(outcome, hparams: dict, settings, load_info: dict, command: str, data: str | Path) -> str:
    m = outcome.test_metrics
    cal = outcome.calibration
    n_params = sum(p.numel() for p in outcome.model.parameters())
    lines = [
        "# verify model: grasp-outcome verification from before/after container scans (paper 000)",
        "",
        f"Architecture `verify.cnn` ({n_params:,} parameters): filters {hparams['filters']}, pooling "
        f"{hparams['pooling']}, dense {hparams['dense_units']}, dropout {hparams['dropout']}. Input: "
        f"{len(outcome.transform.channels)} x "
        f"{outcome.transform.grid.height} x {outcome.transform.grid.width} (standardised difference G = after - before, "
        f"mean {outcome.transform.g_mean:.2f} mm, std {outcome.transform.g_std:.2f} mm; validity masks before/after"
        + (f"; before range, mean {outcome.transform.r_mean:.0f} mm, std {outcome.transform.r_std:.0f} mm"
           if outcome.transform.context else "") + ").",
        "",
        "## Data",
        "",
        f"Simulated by `graspkit verify simulate` (graspkit.sim.container) into `{data}`: {load_info['pairs_total']} "
        f"labelled pairs, {load_info['pairs_kept']} used; dropped {load_info['pairs_dropped']}; rejected states "
        f"{load_info['rejected_states'] or 'none'}.",
        f"Split by sequence: {outcome.split['sequences']} sequences, {outcome.split['pairs']} pairs "
        f"(no sequence on both sides: {outcome.split['leakage_free']}).",
        "",
        "## Training",
        "",
        f"Adam (lr {settings.lr}{', cosine-annealed to 0' if settings.cosine else ''}), binary cross-entropy, {settings.epochs} epochs, batch {settings.batch_size}, "
        f"left-right mirror augmentation, best epoch {outcome.fit.best_epoch} by validation loss, seed {settings.seed}.",
        *([f"Warm start from the bundle `{settings.init}`: its weights, grid and standardisation (not refitted on "
           "this data)."] if settings.init else []),
        "",
        "Command:",
        "",
        "```",
        command,
        "```",
        "",
        "## Metrics (held-out 30 % of the sequences, un-augmented)",
        "",
        f"Decision threshold on p_failure: {outcome.threshold:.4f}, calibrated on the validation sequences to the paper's "
        f"criteria FN < 5 %, FP < 1 % (validation FN {_pct(cal['fn_rate'])}, FP {_pct(cal['fp_rate'])}: "
        f"{'met' if cal['met'] else 'not met'}).",
        "",
        "| metric | value |",
        "|---|---|",
        f"| pairs (success / failure) | {m['pairs']} ({m['successes']} / {m['failures']}) |",
        f"| accuracy, successes | {_pct(m['accuracy_success'])} |",
        f"| accuracy, failures | {_pct(m['accuracy_failure'])} |",
        f"| FN rate (failed grasp called success) | {_pct(m['fn_rate'])} |",
        f"| FP rate (successful grasp called failed) | {_pct(m['fp_rate'])} |",
        f"| ROC AUC | {'n/a' if m['roc_auc'] is None else format(m['roc_auc'], '.4f')} |",
        f"| confusion [[TN, FP], [FN, TP]] | {m['confusion']['matrix']} |",
        f"| paper's criteria met | {m['criteria_met']} |",
        "",
        "Errors per simulated mode:",
        "",
        "| mode | pairs | errors | FN | FP |",
        "|---|---|---|---|---|",
    ]
    for k, d in m.get("per_mode", {}).items():
        lines.append(f"| {k} | {d['pairs']} | {d['errors']} | {d['false_negatives']} | {d['false_positives']} |")
    lines += ["", "Simulated data only: no real container scan was available; performance on real LMS 200 scans "
                  "is unknown."]
    return "\n".join(lines) + "\n"
