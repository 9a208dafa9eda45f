"""The README's results are the results pages' own: every number in a row of the README's
results tables appears in the section of the page that the row links to, so that a number
changed on one page and not on the other fails here."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

NUMBER = re.compile(r"(?<![\w.,−-])[−-]?\d+(?:[ ,]\d{3})*(?:\.\d+)?(?![\w.,]?\d)")
"""A number as the pages write it: `505`, `1 010`, `24.6`, `−222`; not a part of a name
(`Pendulum-v1`, `K8`)."""

LINK = re.compile(r"\]\(docs/([\w.]+\.md)#([\w-]+)\)")


def _anchor(heading: str) -> str:
    """The anchor a Markdown heading gets on GitHub: lower case, punctuation dropped, spaces
    as dashes."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _sections(page: str) -> dict[str, str]:
    """A page's sections by anchor, each with the text up to the next heading of its level or
    higher (a section holds its subsections)."""
    lines = page.splitlines()
    headings = [(i, len(m.group(1)), _anchor(m.group(2)))
                for i, line in enumerate(lines)
                if (m := re.match(r"^(#+) (.*)$", line))]
    sections = {}
    for n, (start, level, anchor) in enumerate(headings):
        end = next((i for i, lvl, _ in headings[n + 1:] if lvl <= level), len(lines))
        sections[anchor] = "\n".join(lines[start:end])
    return sections


PLAIN = re.compile(r"(?<![\w.,−-])[−-]?\d+(?:\.\d+)?(?![\w.]?\d)")
"""A number without thousands: a page's rows of scores (`290 361`) are several numbers."""


def _numbers(text: str, *, also_plain: bool = False) -> set[str]:
    """The numbers of `text` (`1 010` one number); `also_plain` adds each group alone, for a
    page that writes lists of numbers with spaces between them."""
    found = set(NUMBER.findall(text)) | (set(PLAIN.findall(text)) if also_plain else set())
    return {n.replace("−", "-") for n in found}


GENERATED = re.compile(r"^<!-- table .*?^<!-- end table -->\n", re.S | re.M)
"""A table that scripts/results-tables writes from results/: checked against the data instead
(`test_the_pages_tables_are_what_the_committed_runs_give`)."""


def _result_rows() -> list[str]:
    """The typed claims under the README's `## Results`: the rows of its tables (headers and
    rules left out) and its list items, the tables written from data left out."""
    readme = (ROOT / "README.md").read_text()
    results = readme.split("\n## Results", 1)[1].split("\n## ", 1)[0]
    rows = []
    for block in GENERATED.sub("", results).split("\n\n"):
        table = [line for line in block.splitlines() if line.startswith("|")]
        rows.extend(line for line in table[2:] if not line.startswith("|---"))
        items = re.split(r"^- ", block, flags=re.M)[1:] if block.lstrip().startswith("- ") else []
        rows.extend(" ".join(item.split()) for item in items)
    return rows


def test_every_results_row_links_to_a_section_that_holds_its_numbers() -> None:
    rows = _result_rows()
    assert len(rows) >= 10, "the README's typed results"
    pages: dict[str, dict[str, str]] = {}
    for row in rows:
        link = LINK.search(row)
        assert link, f"a README result links to its section: {row[:60]}"
        page, anchor = link.groups()
        sections = pages.setdefault(page, _sections((ROOT / "docs" / page).read_text()))
        assert anchor in sections, f"docs/{page} has no section #{anchor}"
        cells = LINK.sub("]", row)  # the link's own text is no claim
        missing = _numbers(cells) - _numbers(sections[anchor], also_plain=True)
        assert not missing, f"{row[:60]}…: {sorted(missing)} not in docs/{page}#{anchor}"


def test_a_number_changed_on_one_page_only_is_caught() -> None:
    section = "## The pendulum\n\nOne run takes 24.6 s; 44 later trials stay.\n"
    assert _numbers("| `pendulum` | 23 s a run; 44 later trials |") - _numbers(section) == {"23"}
    assert _numbers("1 010 frames, −222, Pendulum-v1, 4 of 5") == {"1 010", "-222", "4", "5"}
    assert "361" in _numbers("scores 290 361 809", also_plain=True)


def _script(name: str):
    """One of scripts/ as a module (they are scripts without a .py suffix)."""
    import importlib.util
    from importlib.machinery import SourceFileLoader
    loader = SourceFileLoader(name.replace("-", "_"), str(ROOT / "scripts" / name))
    spec = importlib.util.spec_from_loader(loader.name, loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def _results_tables():
    """The results-tables command as a module."""
    return _script("results-tables")


def test_the_pages_tables_are_what_the_committed_runs_give():
    tables = _results_tables()
    for page in tables.PAGES:
        text = (ROOT / page).read_text()
        assert tables.rewrite(text, page) == text, (
            f"a table of {page} differs from what results/ gives: run python scripts/results-tables")


def test_the_pages_figures_are_what_the_committed_runs_draw():
    tables = _results_tables()
    for page in tables.PAGES:
        text = (ROOT / page).read_text()
        assert tables.stale_figures(text, page, check=True) == [], (
            f"a figure of {page} differs from what results/ draws: run python scripts/results-tables")


def test_a_figure_drawn_over_is_drawn_back_from_its_runs(tmp_path: Path):
    tables = _results_tables()
    page = tmp_path / "page.md"
    text = "<!-- figure curves results/pendulum -->\n![curves](curves.png)\n"
    (tmp_path / "curves.png").write_bytes(b"not the figure")
    assert tables.stale_figures(text, str(page), check=True) == [f"{page}: curves.png"]
    assert (tmp_path / "curves.png").read_bytes() == b"not the figure", "--check writes nothing"
    tables.stale_figures(text, str(page), check=False)
    assert tables.stale_figures(text, str(page), check=True) == []
    assert (tmp_path / "curves.png").read_bytes() == (ROOT / "docs" / "learning_curves.png").read_bytes()


def test_a_table_typed_over_is_written_back_from_its_runs():
    tables = _results_tables()
    page = (ROOT / "docs" / "results.md").read_text()
    marked = [m for m in tables.MARKER.finditer(page)]
    assert marked, "docs/results.md has no table made from results/"
    first = marked[0]
    row = next(line for line in first["body"].splitlines() if re.match(r"^\| \d+ \|", line))
    cells = row.split(" | ")
    typed_over = page.replace(row, " | ".join([cells[0], "9.99°", *cells[2:]]), 1)
    assert typed_over != page
    assert tables.rewrite(typed_over, "docs/results.md") == page
    unknown = "<!-- table no-such-kind results/x -->\n<!-- end table -->\n"
    try:
        tables.rewrite(unknown, "page")
    except tables.TableError as err:
        assert "unknown table kind 'no-such-kind'" in str(err)
    else:
        raise AssertionError("an unknown kind was written")


def _write_summaries(folder: Path, summaries: list[dict]) -> None:
    """A run folder's `seed-N/summary.json`, one per summary (its `seed` names the folder)."""
    for summary in summaries:
        seed_dir = folder / f"seed-{summary['seed']}"
        seed_dir.mkdir(parents=True)
        (seed_dir / "summary.json").write_text(json.dumps(summary))


def test_stays_judges_the_trials_after_a_first_success_on_both_sets_of_starts(tmp_path: Path):
    tables = _results_tables()
    tables.ROOT = tmp_path

    def trial(k: int, success: bool, evaluated: int | None = None) -> dict:
        record = {"trial": k, "score": 0.0, "success": success, "frames": 505 * k}
        if evaluated is not None:
            record["evaluation"] = {"episodes": 10, "successes": evaluated, "score_median": 0.0}
        return record

    runs = {1: [trial(1, False, 0), trial(2, True, 9), trial(3, False, 7), trial(4, True, 10)],
            2: [trial(1, False), trial(2, False)]}
    _write_summaries(tmp_path / "runs", [{"seed": s, "trials": t} for s, t in runs.items()])
    table = tables.stays(["runs"])
    assert "| 1 | trial 2 | 1 of 2 | 17 of 20 |" in table, table
    assert "| 2 | – | – | – |" in table, table
    assert "| all | | 1 of 2 (50 %) | 17 of 20 (85 %) |" in table, table


def test_at_steps_scores_the_last_trial_within_the_steps_counted_whole(tmp_path: Path):
    tables = _results_tables()
    tables.ROOT = tmp_path

    def trial(k: int, score: float, steps: int) -> dict:
        return {"trial": k, "score": score, "success": score >= 700, "env_steps": steps}

    runs = {1: [trial(1, 10, 5000), trial(2, 520, 15000), trial(3, 480, 20000),
                trial(4, 710, 25000), trial(5, 900, 30000)],
            2: [trial(1, 0, 5000), trial(2, 0, 15000)]}
    _write_summaries(tmp_path / "runs", [{"seed": s, "trials": t} for s, t in runs.items()])
    table = tables.at_steps(["at=25000", "stay=500", "runs"])
    # Seed 1's trial 5 rests on 30 000 steps, past 25 000: its score there is trial 4's.
    assert "| 1 | 710 (trial 4) | trial 4 (25 000) | 2 of 3 |" in table, table
    assert "| 2 | 0 (trial 2) | – | – |" in table, table
    assert "| median, range | 355 (0 … 710) | | 2 of 3 (67 %) |" in table, table
    try:
        tables.at_steps(["at=25000", "runs"])
    except tables.TableError as err:
        assert "at=STEPS stay=SCORE" in str(err)
    else:
        raise AssertionError("a table without its bar was written")


def test_beside_published_scores_each_seed_within_the_steps_and_the_published_medians(
        tmp_path: Path):
    tables = _results_tables()
    tables.ROOT = tmp_path

    def trial(k: int, score: float, steps: int) -> dict:
        return {"trial": k, "score": score, "success": False, "env_steps": steps}

    _write_summaries(tmp_path / "runs", [
        {"seed": 6, "trials": [trial(1, 40, 5000), trial(2, 90, 15000), trial(3, 60, 20000)]},
        {"seed": 7, "trials": [trial(1, 20, 5000)]}])
    peers = tmp_path / "benchmarks" / "peers"
    peers.mkdir(parents=True)
    # Two episodes that end together are one evaluation: seed 0's score at 15 000 is 150.
    (peers / "published.json").write_text(json.dumps({"curves": {"dm_control/x-v0": {"A": {
        "source": {}, "seeds": {"0": {"steps": [8002, 8004, 16000], "scores": [100, 200, 10]},
                                "1": {"steps": [4000, 12000], "scores": [30, 50]}}}}}}))
    table = tables.beside_published(["env=dm_control/x-v0", "at=15000,20000", "runs"])
    assert "| p2t, seed 6 | | 90 (trial 2) | 60 (trial 3) |" in table, table
    # Seed 7 stopped at 5 000 steps: it has no score at 15 000.
    assert "| p2t, seed 7 | | not run | not run |" in table, table
    assert "| **p2t**, median (range) | 6, 7 | 90 (90 … 90), 1 of 2 seeds |" in table, table
    assert "| A (published), median (range) | 2 | 100 (50 … 150) | 30 (10 … 50) |" in table, table
    try:
        tables.beside_published(["env=dm_control/y-v0", "at=15000", "runs"])
    except tables.TableError as err:
        assert "no published curves of dm_control/y-v0" in str(err)
    else:
        raise AssertionError("a table without published curves was written")


def test_returns_row_counts_the_trials_from_one_on_at_the_bar(tmp_path: Path):
    tables = _results_tables()
    tables.ROOT = tmp_path
    trials = [{"trial": k, "score": v, "success": v >= -200, "env_steps": 1000 * (k + 1)}
              for k, v in enumerate([-1109.4, -300.0, -190.0, -260.0, -150.0], start=1)]
    _write_summaries(tmp_path / "runs", [{"seed": 3, "trials": trials}])
    table = tables.returns_row(["bar=-250", "from=3", "runs"])
    assert "| 3 | −1 109 −300 −190 −260 −150 | 4 000 steps | 2 of 3 | −200 |" in table, table


def _write_runs(folder: Path, runs: dict[int, list[dict]], seconds: tuple[float, float, float]) -> None:
    """Run folders of `seed-N/summary.json` and a `trials.csv` whose every trial took
    `seconds` of PCA, training and control."""
    pca, train, control = seconds
    _write_summaries(folder, [{"seed": seed, "trials": trials} for seed, trials in runs.items()])
    for seed, trials in runs.items():
        seed_dir = folder / f"seed-{seed}"
        rows = [f"{t['trial']},{pca},{train},{control}" for t in trials]
        (seed_dir / "trials.csv").write_text("trial,pca_seconds,train_seconds,control_seconds\n"
                                             + "\n".join(rows) + "\n")


def test_learners_sets_a_presets_own_defaults_beside_the_general_learner(tmp_path: Path):
    tables = _results_tables()
    tables.ROOT = tmp_path

    def trials(*successes: bool) -> list[dict]:
        return [{"trial": k, "score": 0.0, "success": s} for k, s in enumerate(successes, start=1)]

    # The own defaults' seed 3 (a test seed of theirs) is not the general learner's: left out.
    _write_runs(tmp_path / "own", {1: trials(False, True, True), 2: trials(True, False, True),
                                   3: trials(True, True, True)}, (1.0, 1.0, 1.0))
    _write_runs(tmp_path / "general", {1: trials(True, True, True), 2: trials(False, False, False)},
                (1.0, 6.0, 3.0))
    table = tables.learners(["arm=own,general"])
    assert "| `arm` | 2, 1 | 2 of 3 | 1, – | 2 of 2 | 10 s [10–10] | 60 % / 30 % / 10 % |" in table, table
    try:
        tables.learners(["arm=own"])
    except tables.TableError as err:
        assert "name=OWN,GENERAL" in str(err)
    else:
        raise AssertionError("a preset without the general learner's runs was written")


def test_headline_splits_the_tuning_seeds_from_the_test_seeds(tmp_path: Path):
    tables = _results_tables()
    tables.ROOT = tmp_path

    def run(seed: int, *returns: float) -> dict:
        trials = [{"trial": k, "frames": 1010 * k, "env_steps": 1000 * k, "score": r,
                   "success": r >= -200} for k, r in enumerate(returns, start=1)]
        return {"seed": seed, "measure": {"kind": "return", "success_at": -200.0}, "trials": trials}

    _write_summaries(tmp_path / "tuning", [run(1, -900, -190, -150), run(2, -900, -800, -700)])
    _write_summaries(tmp_path / "test", [run(6, -180, -300, -170), run(7, -900, -190, -199)])
    table = tables.headline(["arm=tuning,test"])
    # Experience is the environment's steps for a return; the median seed of two that succeed.
    assert "| `arm` | 1, 2 (tuning) | 2, – | 1 of 2: 2 000 [2 000–2 000] | 1 of 1 (100 %) | −425 (−700 … −150) |" in table, table
    assert "|  | 6, 7 (*test*) | 1, 2 | 2 of 2: 1 500 [1 000–2 000] | 2 of 3 (67 %) | −184 (−199 … −170) |" in table, table
    try:
        tables.headline(["arm=tuning,tuning"])
    except tables.TableError as err:
        assert "a seed appears in two" in str(err)
    else:
        raise AssertionError("a seed counted twice was written")


def test_study_writes_the_report_of_the_named_runs_as_the_study_does(tmp_path: Path):
    import shutil

    tables = _results_tables()
    study = tmp_path / "study.toml"
    study.write_text('description = "two presets"\nlearner = "general"\nseeds = "1..2"\n\n'
                     '[[setting]]\nname = "arm"\nenv = "pendulum"\n\n'
                     '[[setting]]\nname = "arms"\nenv = "double-pendulum"\n')
    for name, folder in (("arm", "pendulum"), ("arms", "double-pendulum")):
        for seed in (1, 2):
            shutil.copytree(ROOT / "results" / folder / f"seed-{seed}", tmp_path / name / f"seed-{seed}")
    table = tables.study_report([str(study), f"arm={tmp_path / 'arm'}", f"arms={tmp_path / 'arms'}"])
    # results/pendulum: seeds 1 and 2 first within 10° at trials 2 and 1, 10 trials each;
    # results/double-pendulum's runs are of 7 trials, short of the study's 10.
    assert "| arm | 2 of 2 | 2 of 2 | 2, 1 |" in table, table
    assert "| arms | 0 of 2 | 2 of 2 | 2, 3 |" in table, table
    try:
        tables.study_report([str(study), f"arm={tmp_path / 'none'}"])
    except tables.TableError as err:
        assert "setting=DIR" in str(err)
    else:
        raise AssertionError("a setting without its runs was written")
    runs = [f"arm={tmp_path / 'arm'}", f"arms={tmp_path / 'arms'}"]
    tables.draw_figure("study", [str(study), "figure=study.png", *runs], tmp_path / "drawn.png")
    assert (tmp_path / "drawn.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    try:
        tables.draw_figure("study", [str(study), "figure=nope.png", *runs], tmp_path / "nope.png")
    except tables.TableError as err:
        assert "drew no nope.png (it drew: study.png)" in str(err), err
    else:
        raise AssertionError("a figure the study did not draw was copied")


def _docs_commands():
    """The docs-commands command as a module."""
    return _script("docs-commands")


def test_commands_another_page_ran_are_left_out_and_run_again_where_a_later_one_differs(
        tmp_path: Path, capsys):
    docs = _docs_commands()
    write = "python -c \"open('a', 'w').write('1')\""
    read = "python -c \"import os; assert os.path.exists('a')\""
    more = "python -c \"import os; assert os.path.exists('a'); open('b', 'w')\""
    first, second = tmp_path / "first.md", tmp_path / "second.md"
    first.write_text(f"```sh\n{write}\n{read}\n```\n")
    second.write_text(f"```sh\n{write}  # the same\n{more}\n```\n")
    ran: dict[str, list[str]] = {}
    assert docs.run_document(str(first), ran) == []
    assert docs.run_document(str(second), ran) == [], capsys.readouterr().out
    said = capsys.readouterr().out
    assert f"same  {write}" in said
    assert f"ok    {write}" in said and "again: a later command differs" in said
    assert ran[str(second)] == [write, more]
    assert docs.run_document(str(first), ran) == []
    again = capsys.readouterr().out
    assert "  ok    " not in again and again.count("  same  ") == 2, again
