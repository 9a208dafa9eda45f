"""The report of a peers run: per environment a table (steps to threshold, final return, wall
time, peak memory; p2t's ratios to each peer) and a figure (return against environment steps
and against wall time, one line per agent: the median over seeds, its range shaded), written
into one Markdown page."""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any, Optional

from benches import AGENTS, BENCHES, EVAL_EPISODES, EVAL_SEED, Bench, quick
from provenance import p2t_commit, p2t_learner, stale_reason

LABELS = {
    "p2t": "p2t (from pixels)",
    "sac-state": "SAC from the state",
    "sac-pixels": "SAC from pixels",
}


PUBLISHED = Path(__file__).resolve().parent / "published.json"
"""The published agents' learning curves, from their authors' released score files (the file
names each one's repository, commit and path)."""


EPISODE_STEPS = 1_000
"""Steps of a dm_control episode: a released file's scores less than one episode apart are
episodes run side by side (DreamerV3's 8 parallel environments), one evaluation between them."""


def published(bench: Bench, path: Path = PUBLISHED) -> dict[str, dict[str, Any]]:
    """The published curves of ``bench``'s environment: :func:`published_curves`."""
    return published_curves(bench.env_id, path)


def published_curves(env_id: str, path: Path = PUBLISHED) -> dict[str, dict[str, Any]]:
    """The published curves of an environment, by agent (none where the file or the
    environment is missing), each seed's as its evaluations (:func:`as_evaluations`)."""
    if not path.is_file():
        return {}
    curves = json.loads(path.read_text())["curves"].get(env_id, {})
    return {agent: {**entry, "seeds": {seed: as_evaluations(curve)
                                       for seed, curve in entry["seeds"].items()}}
            for agent, entry in curves.items()}


def as_evaluations(curve: dict[str, list[float]]) -> dict[str, list[float]]:
    """A published seed's curve as evaluations: the scores of episodes that ended less than an
    episode's steps after the one before (parallel environments' training episodes) become
    one, their mean at the last one's steps, as a measured evaluation is the mean return of
    its episodes. A file that evaluates apart (DrQ-v2, MR.Q) keeps its points."""
    groups: list[list[tuple[float, float]]] = []
    for x, s in zip(curve["steps"], curve["scores"]):
        if groups and x - groups[-1][-1][0] < EPISODE_STEPS:
            groups[-1].append((x, s))
        else:
            groups.append([(x, s)])
    return {"steps": [g[-1][0] for g in groups],
            "scores": [statistics.fmean(s for _, s in g) for g in groups]}


def score_at(curve: dict[str, list[float]], steps: int) -> Optional[float]:
    """A published seed's score at its last evaluation at or before ``steps`` (``None`` if it
    has none by then)."""
    at = [s for x, s in zip(curve["steps"], curve["scores"]) if x <= steps]
    return at[-1] if at else None


def first_at(curve: dict[str, list[float]], threshold: float,
             up_to: Optional[int] = None) -> Optional[int]:
    """A published seed's steps to its first score at or above ``threshold`` (within
    ``up_to`` steps, where given)."""
    for x, s in zip(curve["steps"], curve["scores"]):
        if up_to is not None and x > up_to:
            return None
        if s >= threshold:
            return int(x)
    return None


def published_lines(bench: Bench, curves: dict[str, dict[str, Any]]) -> list[str]:
    """The published agents beside the measured ones: per agent its seeds' median score (and
    range) at 50 000 steps and at the budget, and its median seed's steps to the threshold."""
    if not curves:
        return []
    budgets = sorted({50_000, bench.budget})
    rows = [
        "Published, for context (their authors' released score files, their own evaluations "
        "and machines; not measured here; the steps are the task's environment steps; "
        "DreamerV3's score at a step is the mean of the 8 training episodes its parallel "
        "environments ended together, as a measured score is the mean of its episodes):",
        "",
        "| agent | seeds | "
        + " | ".join(f"score at {fmt_steps(b)}, median (range)" for b in budgets)
        + f" | steps to first ≥ {fmt(bench.threshold)} within {fmt_steps(bench.budget)}, "
        "median seed | source |",
        "|---|---|" + "---|" * len(budgets) + "---|---|",
    ]
    for agent, entry in curves.items():
        seeds = list(entry["seeds"].values())
        cells = []
        for budget in budgets:
            scores = [v for v in (score_at(c, budget) for c in seeds) if v is not None]
            cells.append(f"{fmt(statistics.median(scores))} ({fmt(min(scores))} … "
                         f"{fmt(max(scores))})" if scores else "–")
        first = median_or_none([first_at(c, bench.threshold, bench.budget) for c in seeds])
        source = entry["source"]
        rows.append(f"| {agent} (published) | {len(seeds)} | {' | '.join(cells)} | "
                    f"{fmt_steps(first)} | `{source['repository']}` "
                    f"{source['commit'][:12]}, `{source['path']}` |")
    rows.append("")
    rows += [f"- {agent}: {entry['source']['unit']}" for agent, entry in curves.items()]
    return [*rows, ""]


def published_medians(curves: dict[str, dict[str, Any]], up_to: int):
    """Each published agent's median over seeds, on a grid of steps up to ``up_to``."""
    import numpy as np

    for agent, entry in curves.items():
        seeds = [c for c in entry["seeds"].values() if c["steps"]]
        # Up to the last step every seed reaches, so that each point is a median of them all.
        grid = np.linspace(0, min(up_to, *(c["steps"][-1] for c in seeds)), 101)
        per_seed = [np.interp(grid, c["steps"], c["scores"]) for c in seeds]
        yield agent, len(seeds), grid, np.median(np.array(per_seed), axis=0)


def load(out: Path, bench: Bench) -> dict[str, list[dict[str, Any]]]:
    """The finished results of ``bench`` in ``out``, by agent, in seed order."""
    found: dict[str, list[dict[str, Any]]] = {}
    for agent in AGENTS:
        paths = sorted((out / bench.slug / agent).glob("seed-*/result.json"),
                       key=lambda p: int(p.parent.name.split("-")[1]))
        results = [json.loads(p.read_text()) for p in paths]
        if results:
            found[agent] = results
    return found


def steps_to(result: dict[str, Any], threshold: float) -> Optional[int]:
    """Environment steps behind the first evaluation at or above ``threshold``."""
    for e in result["evaluations"]:
        if e["mean_return"] >= threshold:
            return e["env_steps"]
    return None


def return_at(result: dict[str, Any], steps: int) -> Optional[float]:
    """The mean return of the last evaluation at or before ``steps`` (``None`` if none, or if
    the run stopped before ``steps``)."""
    if result["settings"]["budget"] < steps:
        return None
    evaluations = result["evaluations"]
    return score_at({"steps": [e["env_steps"] for e in evaluations],
                     "scores": [e["mean_return"] for e in evaluations]}, steps)


def median_or_none(values: list[Optional[float]]) -> Optional[float]:
    """The median, counting a seed that never got there as beyond every other (``None`` if
    half or more never did)."""
    if not values:
        return None
    ranked = sorted(values, key=lambda v: float("inf") if v is None else v)
    n = len(ranked)
    lower, upper = ranked[(n - 1) // 2], ranked[n // 2]
    if lower is None or upper is None:
        return None
    return (lower + upper) / 2


def fmt_steps(v: Optional[float]) -> str:
    return "–" if v is None else f"{v:,.0f}".replace(",", " ")


def fmt(v: float, digits: int = 0) -> str:
    text = f"{v:,.{digits}f}".replace(",", " ")
    return text.replace("-", "−")


def table(bench: Bench, found: dict[str, list[dict[str, Any]]]) -> list[str]:
    bars = [bench.threshold, *bench.also_at]
    # Where the budget is past 50 000 steps, the score there too: the published tables' other
    # column.
    midway = 50_000 if bench.budget > 50_000 else None
    rows = [
        "| agent | seeds | "
        + " | ".join(f"steps to first ≥ {fmt(bar)} per seed (median)" for bar in bars)
        + (f" | return at {fmt_steps(midway)} per seed (median)" if midway else "")
        + " | final return, median (range) | wall time per seed, median (range) "
        "| peak memory, median | learning seconds per 1 000 steps |",
        "|---|---|" + "---|" * len(bars) + ("---|" if midway else "") + "---|---|---|---|",
    ]
    medians: dict[str, tuple[Optional[float], float]] = {}
    for agent, results in found.items():
        steps = [steps_to(r, bench.threshold) for r in results]
        finals = [r["evaluations"][-1]["mean_return"] for r in results]
        walls = [r["evaluations"][-1]["wall_s"] for r in results]
        memory = statistics.median(r["peak_rss_mib"] for r in results)
        budget = results[0]["settings"]["budget"]
        per_k = statistics.median(w / budget * 1000 for w in walls)
        medians[agent] = (median_or_none(steps), statistics.median(walls))
        seeds = ",".join(str(r["seed"]) for r in results)
        to_bars = ""
        for bar in bars:
            at = [steps_to(r, bar) for r in results]
            to_bars += f"| {', '.join(fmt_steps(s) for s in at)} ({fmt_steps(median_or_none(at))}) "
        if midway:
            at = [return_at(r, midway) for r in results]
            known = [v for v in at if v is not None]
            to_bars += (f"| {', '.join('–' if v is None else fmt(v) for v in at)} "
                        f"({fmt(statistics.median(known)) if known else '–'}) ")
        rows.append(
            f"| {LABELS[agent]} | {seeds} {to_bars}"
            f"| {fmt(statistics.median(finals))} ({fmt(min(finals))} … {fmt(max(finals))}) "
            f"| {fmt(statistics.median(walls))} s ({fmt(min(walls))} … {fmt(max(walls))}) "
            f"| {fmt(memory)} MiB | {per_k:.1f} s |"
        )
    rows.append("")
    every = [e.get("cost_agreement") for r in found.get("p2t", []) for e in r["evaluations"]]
    agreements = [a for a in every if a is not None]
    if agreements:
        undefined = len(every) - len(agreements)
        rows.append(
            f"- p2t's cost-task agreement (Spearman's ρ of each trained-on frame's feature "
            f"distance to the goal against minus its reward, per trial, all seeds): "
            f"{min(agreements):.2f} … {max(agreements):.2f}, median "
            f"{statistics.median(agreements):.2f}"
            + (f"; undefined in {undefined} of {len(every)} trials, whose frames all had the "
               "same reward" if undefined else "")
            + "."
        )
    if "p2t" in medians:
        own_steps, own_wall = medians["p2t"]
        own_budget = found["p2t"][0]["settings"]["budget"]
        for agent, (steps, wall) in medians.items():
            if agent == "p2t":
                continue
            budget = found[agent][0]["settings"]["budget"]
            if budget != own_budget and off_budget(bench, agent, budget):
                rows.append(f"- p2t against {LABELS[agent]}: not compared, its runs are of "
                            f"{fmt_steps(budget)} steps and p2t's of {fmt_steps(own_budget)}.")
                continue
            if own_steps is not None and steps is not None:
                ratio = f"{own_steps / steps:.2f}× the steps"
            elif own_steps is not None:
                ratio = "p2t reaches it where the peer's median seed does not"
            elif steps is not None:
                ratio = "the peer's median seed reaches it where p2t's does not"
            else:
                ratio = "neither median seed reaches it"
            rows.append(f"- p2t against {LABELS[agent]}: to the threshold {ratio}; "
                        f"wall time {own_wall / wall:.2f}× the peer's.")
        rows.append("")
    return rows


def off_budget(bench: Bench, agent: str, budget: int) -> bool:
    """Whether ``agent``'s runs, of ``budget`` steps, are of another budget than this harness
    gives it (runs of an earlier harness), rather than of the smaller one it gives the agent on
    purpose (pixel SAC on Pendulum-v1)."""
    return budget != bench.budget_of(agent)


def figure(bench: Bench, found: dict[str, list[dict[str, Any]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    import numpy as np

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for agent, results in found.items():
        steps = [e["env_steps"] for e in results[0]["evaluations"]]
        n = min(len(r["evaluations"]) for r in results)
        returns = np.array([[e["mean_return"] for e in r["evaluations"][:n]] for r in results])
        walls = np.array([[e["wall_s"] for e in r["evaluations"][:n]] for r in results])
        median = np.median(returns, axis=0)
        for ax, x in ((axes[0], np.array(steps[:n])), (axes[1], np.median(walls, axis=0))):
            (line,) = ax.plot(x, median, marker="o", ms=3, label=f"{LABELS[agent]} ({len(results)} seeds)")
            ax.fill_between(x, returns.min(axis=0), returns.max(axis=0), alpha=0.18,
                            color=line.get_color())
    # The published agents in colours of their own, apart from the measured ones'.
    colours = iter(("tab:red", "tab:purple", "tab:brown", "tab:pink"))
    for agent, n, grid, median in published_medians(published(bench), bench.budget):
        axes[0].plot(grid, median, ls="--", lw=1.2, color=next(colours, "tab:gray"),
                     label=f"{agent}, published ({n} seeds)")
    axes[1].set_xscale("log")
    # Minor labels on a log axis of less than a decade overprint each other.
    axes[1].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    for ax in axes:
        ax.axhline(bench.threshold, color="grey", ls="--", lw=1)
        for bar in bench.also_at:
            ax.axhline(bar, color="grey", ls=":", lw=1)
        ax.grid(alpha=0.3)
    axes[0].set_xlabel("environment steps of experience")
    axes[1].set_xlabel("wall time of learning, s (log scale; this machine, one core per run)")
    episodes = next(iter(found.values()))[0]["settings"]["eval_episodes"]
    axes[0].set_ylabel(f"mean return of {episodes} evaluation episodes")
    axes[0].legend(fontsize=8)
    dotted = "".join(f", dotted: {fmt(bar)}" for bar in bench.also_at)
    fig.suptitle(f"{bench.env_id}: median over seeds, range shaded; dashed: "
                 f"{fmt(bench.threshold)}{dotted}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(out: Path, page: Path, quick_run: bool = False) -> int:
    lines = [
        "# p2t beside Stable-Baselines3",
        "",
        "Written by `python benchmarks/peers/peers.py report` from the runs of "
        "`benchmarks/peers/peers.py run` (see `benchmarks/peers/README.md`). Every agent of an "
        "environment has the same budget of environment steps per seed and is scored at the "
        f"same steps by one evaluator: the mean return of {EVAL_EPISODES} whole episodes from "
        f"`env.reset(seed={EVAL_SEED} + i)`, the same starts for every agent and seed. Wall "
        "time is the learning behind each evaluated policy, evaluations excluded; peak memory "
        "is the run's process' maximum resident set.",
        "",
    ]
    any_found = False
    page.parent.mkdir(parents=True, exist_ok=True)
    for bench in BENCHES.values():
        if quick_run:
            bench = quick(bench)
        found = load(out, bench)
        curves = published(bench)
        if not found:
            if curves and not quick_run:
                lines += [f"## {bench.env_id}", "",
                          f"Not run here yet: `python benchmarks/peers/peers.py run --env "
                          f"{bench.env_id}` ({fmt_steps(bench.budget)} steps, seeds "
                          f"{', '.join(map(str, bench.seeds))}).", "",
                          *published_lines(bench, curves)]
            continue
        any_found = True
        cpu = next(iter(found.values()))[0]["cpu"]
        image = page.parent / f"peers_{bench.slug.replace('-', '_').lower()}.png"
        figure(bench, found, image)
        dashed = " (dashed: the published agents' median seeds)" if curves else ""
        lines += [f"## {bench.env_id}", "", *settings_lines(bench, found), "", *table(bench, found),
                  *published_lines(bench, curves),
                  f"![{bench.env_id}: return against steps and wall time{dashed}]({image.name})",
                  "", f"CPU: {cpu}.", ""]
    if not any_found:
        print(f"error: no finished runs in {out}")
        return 1
    page.write_text("\n".join(lines))
    print(f"wrote {page}")
    return 0


def provenance_line(results: list[dict[str, Any]], current: Optional[str],
                    learner: Optional[str]) -> str:
    """Which p2t made p2t's results, and whether they are stale for the checkout at
    ``current`` with learner ``learner``: a result another learner made no longer stands for
    p2t as it is."""
    said = [r["p2t"] for r in results if (r.get("p2t") or {}).get("commit")]
    stale = [(r["seed"], stale_reason(r, current, learner)) for r in results]
    stale = [(seed, why) for seed, why in stale if why]
    if said:
        made = sorted({p["commit"][:12] for p in said})
        configs = sorted({(p.get("config_sha256") or "unknown")[:12] for p in said})
        line = (f"- p2t's results were made by p2t at {', '.join(made)} "
                f"(`config.toml` SHA-256 {', '.join(configs)})")
    else:
        seeds = ", ".join(str(r["seed"]) for r in results)
        return (f"- p2t's results (seeds {seeds}) do not say which p2t made them: **stale**, "
                "made before results recorded it.")
    if stale:
        seeds = ", ".join(str(seed) for seed, _ in stale)
        line += f". **Stale** for this checkout (seeds {seeds}): {stale[0][1]}"
    return line + "."


def settings_lines(bench: Bench, found: dict[str, list[dict[str, Any]]]) -> list[str]:
    lines = []
    for agent, results in found.items():
        s = results[0]["settings"]
        lines.append(
            f"- {LABELS[agent]}: {fmt_steps(s['budget'])} steps, evaluated every "
            f"{fmt_steps(s['eval_every'])}; a decision every {s['frame_skip']} step(s)"
            + (f"; SAC {s['sac'] or 'SB3 defaults'}" if agent != "p2t" else "")
            + (f"; frames {s['side']}×{s['side']} gray" if agent != "sac-state" else "")
            + (f" (p2t also with {', '.join(s['p2t_overrides'])})"
               if agent == "p2t" and s["p2t_overrides"] else "")
            + (f"; **not the harness's budget of {fmt_steps(bench.budget_of(agent))}**: run "
               "before it was set" if off_budget(bench, agent, s["budget"]) else "")
        )
    if "p2t" in found:
        lines.append(provenance_line(found["p2t"], p2t_commit(), p2t_learner()))
    return lines
