"""Paired comparisons of two methods on the same episodes and trials (the ``compare:`` pairs).

Both methods run every (episode, trial) with the same start and seed, so the runs pair up: McNemar's
exact test on the discordant pairs for the binary outcomes (success, tracking failure, collision) and a
paired bootstrap of the per-run differences for SPL. Each comes with its p-value and a verdict in words.
"""

from __future__ import annotations

from toolkit.metrics.navigation import mcnemar_exact, paired_bootstrap

ALPHA = 0.05
OUTCOMES = {  # name -> (label, predicate, higher is better)
    "success": ("SR", lambda r: bool(r["success"]), True),
    "tracking_failure": ("TFR", lambda r: r["outcome"] == "tracking_failure", False),
    "collision": ("CR", lambda r: r["outcome"] == "collision", False),
}


def paired_comparison(rows: list[dict], a: str, b: str) -> dict:
    """Method ``b`` against ``a`` over the (episode, trial) runs both have."""
    ra = {(r["episode_id"], r["trial"]): r for r in rows if r["method"] == a}
    rb = {(r["episode_id"], r["trial"]): r for r in rows if r["method"] == b}
    keys = sorted(ra.keys() & rb.keys())
    n = len(keys)
    out: dict = {"a": a, "b": b, "pairs": n}
    verdicts = []
    for name, (label, pred, higher_better) in OUTCOMES.items():
        only_a = sum(pred(ra[k]) and not pred(rb[k]) for k in keys)
        only_b = sum(pred(rb[k]) and not pred(ra[k]) for k in keys)
        p = mcnemar_exact(only_a, only_b)
        out[name] = {
            "rate_a": round(sum(pred(ra[k]) for k in keys) / n, 4) if n else 0.0,
            "rate_b": round(sum(pred(rb[k]) for k in keys) / n, 4) if n else 0.0,
            "only_a": only_a,
            "only_b": only_b,
            "p": round(p, 4),
        }
        verdicts.append(_verdict(label, a, b, only_b - only_a, p, n, higher_better))
    spl = paired_bootstrap([ra[k]["spl"] for k in keys], [rb[k]["spl"] for k in keys])
    out["spl"] = {
        "mean_diff": round(spl["mean"], 4),
        "ci95": [round(v, 4) for v in spl["ci95"]],
        "p": round(spl["p"], 4),
    }
    verdicts.append(_verdict("SPL", a, b, spl["mean"], spl["p"], n, True))
    out["verdicts"] = verdicts
    return out


def p_text(p: float) -> str:
    """A p-value as reports print it: three decimals, and ``p < 0.001`` rather than a misleading 0.000."""
    return "p < 0.001" if p < 0.0005 else f"p = {p:.3f}"


def _verdict(label: str, a: str, b: str, b_minus_a: float, p: float, n: int, higher_better: bool) -> str:
    if p >= ALPHA or b_minus_a == 0:
        return f"{label}: {a} and {b} not distinguishable at this size ({p_text(p)}, {n} paired runs)"
    better = b if (b_minus_a > 0) == higher_better else a
    worse = a if better == b else b
    return f"{label}: {better} better than {worse} ({p_text(p)}, {n} paired runs)"
