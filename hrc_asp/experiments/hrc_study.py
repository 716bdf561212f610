"""The human-robot experiment: who should do what, with a fatigued human beside the robot.

For each seed: train the robot on ``RobotAssist-v0`` and a shared robot-human policy on the
PettingZoo environment, then run evaluation episodes of five teams: the human alone (the
single-agent best wanted sequence), a random robot, a greedy robot (critical path first) and
the trained robot, each beside the simulated human, and the jointly trained pair. Each seed
is one trial of :mod:`hrc_asp.experiments.runner` (CSV of episodes plus a JSON record), so an
interrupted study resumes; the report gives makespan, unwanted rate and the human's peak
fatigue, mean ± std over seeds, and Gantt charts of the trained teams with the human's fatigue
under them.

The team dynamics' rules are part of the study (:class:`~hrc_asp.mdp.rules.TeamRules`: what
the robot does after both picked the same task, the human's fatigue limit as a verdict or a
hard constraint, stochastic task times). Once per study, :func:`run_hrc_study` also computes
the exact team optimum under those rules (:func:`~hrc_asp.solver.team.solve_team`,
deterministic times) and keeps it in ``hrc_study.json``; the report gives every team's gap to
it.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hrc_asp.errors import ConfigurationError, HrcAspError, StudyError
from hrc_asp.experiments import runner
from hrc_asp.experiments.runner import TrialOutput, signature_of
from hrc_asp.humans.fatigue import over_limit
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.output import markdown_text, terminal_safe, write_atomically
from hrc_asp.problem.io import load_problem, problem_to_dict
from hrc_asp.seeding import check_seeds, trial_seeds
from hrc_asp.solver.dp import solve

METHODS = ("human alone", "random robot", "greedy robot", "trained robot", "trained pair")
COLUMNS = ("method", "seed", "episode", "makespan", "unwanted", "peak_fatigue",
           "fatigue_violation", "rests", "invalid_actions", "conflicts", "sequence")
#: Part of every seed's signature: bump when a change alters the numbers of the robot's or the
#: pair's training, the team environment or the human models, so that older trials are rerun.
VERSION = 3
#: Seconds the exact team optimum may search (past it: the best found, not proven optimal).
OPTIMUM_TIME_LIMIT = 60.0


@dataclass(frozen=True)
class HRCStudyConfig:
    """What to run: problem, human model, seeds, budgets and the team's rules."""

    problem: str = "airplane"
    human_model: str | None = None  # None: the problem's [human] model
    human_options: dict[str, Any] = field(default_factory=dict)
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    robot_steps: int = 50_000
    joint_steps: int = 100_000
    episodes: int = 20
    rules: TeamRules = field(default_factory=TeamRules)

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ConfigurationError("at least one seed is needed")
        check_seeds(self.seeds)
        if not isinstance(self.rules, TeamRules):
            raise ConfigurationError(f"rules must be a TeamRules, got {self.rules!r}")
        for name in ("robot_steps", "joint_steps", "episodes"):
            if getattr(self, name) < 1:
                raise ConfigurationError(f"{name} must be at least 1, got {getattr(self, name)}")

    def as_dict(self) -> dict[str, Any]:
        """The configuration as JSON, the rules' fields beside the others (``hrc_study.json``'s
        ``config``)."""
        facts = asdict(self)
        return {**facts, **facts.pop("rules")}

    def signature(self, seed: int) -> str:
        """Hash of everything that decides one seed's numbers (a stale trial is rerun)."""
        from hrc_asp.policies.team.ppo import PairPPO, RobotPPO

        return signature_of({**self.as_dict(), "seeds": None, "seed": seed, "version": VERSION,
                             "problem": problem_to_dict(load_problem(self.problem)),
                             "ppo": dict(RobotPPO.defaults), "pair_copies": PairPPO.copies})


def _name(seed: int) -> str:
    return f"seed{seed:02d}"


def _log(out: Path, seed: int) -> Path:
    return out / "trials" / f"{_name(seed)}.csv"


@dataclass(frozen=True)
class HRCTrial:
    """One seed of the study (a :class:`~hrc_asp.experiments.runner.Trial`): train both
    learners, then evaluate the five teams."""

    columns: ClassVar[tuple[str, ...]] = COLUMNS

    config: HRCStudyConfig
    seed: int

    @property
    def name(self) -> str:
        return _name(self.seed)

    @property
    def expected_rows(self) -> int:
        """One row per team and evaluation episode."""
        return len(METHODS) * self.config.episodes

    def signature(self) -> str:
        return self.config.signature(self.seed)

    def identity(self) -> dict[str, Any]:
        return {"seed": self.seed}

    def produce(self, out: Path) -> TrialOutput:
        """Train both learners (saving them under ``out/policies``), evaluate the five teams."""
        import torch

        from hrc_asp.envs.hrc_assembly_v0 import parallel_env
        from hrc_asp.policies.baselines import RandomPolicy
        from hrc_asp.policies.team.baselines import GreedyRobotPolicy
        from hrc_asp.policies.team.evaluate import human_alone_episode, play_team_episode
        from hrc_asp.policies.team.ppo import PairPPO, RobotPPO

        config, seed = self.config, self.seed
        torch.set_num_threads(1)
        problem = load_problem(config.problem)
        solution = solve(problem)  # before training: a problem too large fails at once
        best = solution.best_wanted_sequence or solution.optimal_sequences[0]
        kwargs = {"human_model": config.human_model, "human_options": config.human_options,
                  "rules": config.rules}
        start = time.perf_counter()
        robot = RobotPPO(problem, seed, env_kwargs=kwargs).learn(steps=config.robot_steps)
        pair = PairPPO(problem, seed, env_kwargs=kwargs).learn(steps=config.joint_steps)
        train_time = time.perf_counter() - start
        facts = {"problem": config.problem, "human_model": config.human_model,
                 "human_options": config.human_options, **config.rules.as_dict()}
        for result in (robot, pair):
            trained_on = result.policy.trained_on or {}
            result.policy.save(out / "policies" / f"{trained_on['mode']}-seed{seed:02d}",
                               trained_on={**facts, **trained_on})

        greedy = GreedyRobotPolicy(problem)
        robot_policy, pair_policy = robot.policy, pair.policy

        def team_episode(robot: Any, human: Any, s: int) -> dict[str, Any]:
            return {**play_team_episode(env, robot, human, s),
                    "fatigue_limit": env.team.human.fatigue_limit}  # a drawn human's own

        teams: dict[str, Callable[[int], dict[str, Any]]] = {
            "human alone": lambda s: human_alone_episode(
                problem, config.human_model, config.human_options, list(best), s, config.rules),
            # The robot's generator is not the environment's (seeded with s too).
            "random robot": lambda s: team_episode(RandomPolicy(trial_seeds(s).learner), None, s),
            "greedy robot": lambda s: team_episode(greedy, None, s),
            "trained robot": lambda s: team_episode(robot_policy, None, s),
            "trained pair": lambda s: team_episode(pair_policy, pair_policy, s),
        }
        env = parallel_env(problem=problem, invalid_action="raise", **kwargs)
        rows, gantt, fatigue, limits = [], {}, {}, {}
        for method, episode_fn in teams.items():
            for episode in range(config.episodes):
                summary = episode_fn(10_000 * seed + episode)
                limit = summary["fatigue_limit"]
                if episode == 0:
                    gantt[method] = summary["schedule"]
                    fatigue[method] = summary["fatigue_trace"]
                    limits[method] = None if limit is None else float(limit)
                rows.append({"method": method, "seed": seed, "episode": episode,
                             "makespan": repr(float(summary["makespan"])),
                             "unwanted": int(summary["unwanted"]),
                             "peak_fatigue": repr(float(summary["peak_fatigue"])),
                             "fatigue_violation": int(over_limit(summary["peak_fatigue"],
                                                                       limit)),
                             "rests": int(summary["rests"]),
                             "invalid_actions": sum(summary.get("invalid_actions", {}).values()),
                             "conflicts": int(summary["conflicts"]),
                             "sequence": " ".join(map(str, summary["sequence"]))})
        return TrialOutput(rows, before={"train_time_s": train_time,
                                         "wall_time_s": time.perf_counter() - start},
                           after={"gantt_episode_0": gantt, "fatigue_episode_0": fatigue,
                                  "fatigue_limit_episode_0": limits})


def is_complete(out: Path, config: HRCStudyConfig, seed: int) -> bool:
    """Whether the seed's trial is on disk, made with ``config``, with the log it recorded."""
    return runner.is_complete(out, HRCTrial(config, seed))


def run_seed(config: HRCStudyConfig, seed: int, out: Path) -> dict[str, Any]:
    """Train both learners for one seed, evaluate the five teams, write the trial."""
    return runner.run_trial(HRCTrial(config, seed), out)


def _run_seed_trial(trial: HRCTrial, out: Path) -> dict[str, Any]:
    return run_seed(trial.config, trial.seed, out)


def run_hrc_study(config: HRCStudyConfig, out: Path, jobs: int | None = None,
                  on_done: Callable[[int, dict[str, Any] | None], None] | None = None,
                  backend: runner.Backend = "local", address: str | None = None,
                  ) -> dict[str, Any]:
    """Run every seed not yet complete in ``out`` (in parallel over ``jobs`` processes).

    ``on_done(seed, record)`` is called after each seed (``record`` is None for a seed that
    was already complete). ``backend`` and ``address``: as for
    :func:`~hrc_asp.experiments.runner.run_trials`.
    """
    def done(trial: HRCTrial, record: dict[str, Any] | None) -> None:
        if on_done is not None:
            on_done(trial.seed, record)

    trials = [HRCTrial(config, seed) for seed in config.seeds]
    ran = runner.run_trials(trials, out, jobs, done, run=_run_seed_trial, backend=backend,
                            address=address)
    optimum, note = study_optimum(config, out / "hrc_study.json")
    facts = {"config": config.as_dict(), "ran": ran.ran, "jobs": ran.jobs,
             "wall_time_s": ran.wall_time_s, "optimum": optimum, "optimum_note": note,
             "optimum_key": _optimum_key(config)}
    runner.write_json(out / "hrc_study.json", facts)
    return facts


def _optimum_key(config: HRCStudyConfig) -> str:
    """Hash of what decides the team optimum (not the seeds, budgets or task-time noise)."""
    return signature_of({"problem": problem_to_dict(load_problem(config.problem)),
                         "human_model": config.human_model,
                         "human_options": config.human_options, "version": VERSION,
                         "time_limit": OPTIMUM_TIME_LIMIT,
                         **config.rules.deterministic().as_dict()})


def study_optimum(config: HRCStudyConfig, previous: Path | None = None,
                  ) -> tuple[dict[str, Any] | None, str | None]:
    """The exact team optimum of the study's problem, human model and dynamics (the JSON of
    ``hrc-asp solve --team --json``), or None and why not.

    Computed once per study rather than per seed or per report: it depends on none of the
    seeds, and its search may take up to :data:`OPTIMUM_TIME_LIMIT` s. ``previous`` (the
    study's ``hrc_study.json``) supplies it again when it was made for the same problem, human
    model and dynamics. A human model that draws its parameters anew for each episode has no
    single optimum; one the search cannot take is left out with the search's message.
    """
    from hrc_asp.humans import make_human
    from hrc_asp.humans.randomized import RandomizedHuman
    from hrc_asp.solver.team import solve_team

    key = _optimum_key(config)
    if previous is not None and previous.is_file():
        with contextlib.suppress(ValueError, OSError):
            facts = json.loads(previous.read_text())
            if isinstance(facts, dict) and facts.get("optimum_key") == key:
                return facts.get("optimum"), facts.get("optimum_note")
    problem = load_problem(config.problem)
    human = make_human(config.human_model, problem, **config.human_options)
    if isinstance(human, RandomizedHuman):
        return None, (f"none: the {human.name} human draws its parameters anew for each "
                      "episode, so no single schedule is optimal")
    try:
        solution = solve_team(problem, config.human_model, config.human_options,
                              rules=config.rules, time_limit=OPTIMUM_TIME_LIMIT)
    except HrcAspError as error:
        return None, f"none: {error}"
    if solution.makespan is None:
        return None, ("none: no wanted team assembly exists" if solution.optimal else
                      f"none: no wanted team assembly found within {OPTIMUM_TIME_LIMIT:g} s")
    return solution.to_dict(), None


def recorded_results(out: Path, seeds: tuple[int, ...]) -> tuple[list[dict[str, Any]], list[str]]:
    """The episode rows of every seed whose trial is recorded, and the names of the seeds'
    logs that are not (no record, another file than recorded, unreadable)."""
    per_seed, ignored = runner.recorded_logs(out, lambda _, rows: rows,
                                             names=map(_name, seeds), columns=COLUMNS)
    return [row for rows in per_seed for row in rows], ignored


def read_results(out: Path, seeds: tuple[int, ...]) -> list[dict[str, Any]]:
    """:func:`recorded_results`' rows; one warning names the logs left out, if any."""
    rows, ignored = recorded_results(out, seeds)
    if ignored:
        warnings.warn(f"{terminal_safe(out / 'trials')}: {runner.ignored_note(ignored)}",
                      stacklevel=2)
    return rows


_MEANS = ("makespan", "unwanted", "peak_fatigue", "conflicts", "fatigue_violation", "rests")


def summarize_hrc(rows: list[dict[str, Any]], optimum: float | None = None,
                  ) -> list[dict[str, Any]]:
    """Per method: mean ± std over seeds of the per-seed means.

    ``violations`` is the share of episodes whose peak fatigue passed the human's limit,
    ``rests`` the constraint's rests per episode; with the team ``optimum``'s makespan given,
    ``gap``/``gap_std`` are over seeds of the per-seed mean makespan minus it.
    """
    table = []
    for method in METHODS:
        per_seed: dict[str, list[list[float]]] = {}
        for row in rows:
            if row["method"] == method:
                values = per_seed.setdefault(row["seed"], [[] for _ in _MEANS])
                for column, value in zip(values, _MEANS, strict=True):
                    column.append(float(row[value]))
        if not per_seed:
            continue
        means = np.array([[np.mean(v) for v in values] for values in per_seed.values()])
        invalid = sum(int(r["invalid_actions"]) for r in rows if r["method"] == method)
        entry = {"method": method, "seeds": len(per_seed),
                 "makespan": means[:, 0].mean(), "makespan_std": means[:, 0].std(),
                 "unwanted": means[:, 1].mean(), "unwanted_std": means[:, 1].std(),
                 "peak_fatigue": means[:, 2].mean(), "peak_fatigue_std": means[:, 2].std(),
                 "invalid_actions": invalid,
                 "conflicts": means[:, 3].mean(), "conflicts_std": means[:, 3].std(),
                 "violations": means[:, 4].mean(), "violations_std": means[:, 4].std(),
                 "rests": means[:, 5].mean(), "rests_std": means[:, 5].std()}
        if optimum is not None:
            gaps = means[:, 0] - optimum
            entry.update(gap=gaps.mean(), gap_std=gaps.std())
        table.append(entry)
    return table


def start_order(schedule: dict[str, list[list[float]]]) -> str:
    """The tasks of a team schedule in the order they start, each marked with its agent's
    initial (the human's first at a common start)."""
    works = [(float(start), agent != "human", tid, agent[:1])
             for agent, rows in schedule.items() for tid, start, _ in rows]
    return " ".join(f"{tid}{initial}" for _, _, tid, initial in sorted(works))


def _figure(save_gantt: Callable[..., Path], path: Path, schedule: dict[str, Any], title: str,
            fatigue: list[list[float]] | None, limit: float | None) -> None:
    """One Gantt chart of the report (the human's fatigue under it when recorded)."""
    end = max((e for rows_ in schedule.values() for _, _, e in rows_), default=0.0)
    save_gantt(path, {agent: [tuple(x) for x in rows_] for agent, rows_ in schedule.items()},
               f"{title}: makespan {end:.1f} t.u.", end,
               fatigue=None if fatigue is None else [tuple(p) for p in fatigue],
               fatigue_limit=limit)


def optimum_fatigue(config: dict[str, Any], problem: Any, optimum: dict[str, Any],
                    ) -> tuple[list[list[float]] | None, float | None]:
    """The human's fatigue trace along the optimum's schedule (its joint actions replayed in
    the team dynamics, as the search reset them) and the human's fatigue limit."""
    from hrc_asp.humans import make_human
    from hrc_asp.mdp.team import TeamAssembly

    human = make_human(config["human_model"], problem, **config["human_options"])
    team = TeamAssembly(problem, human, TeamRules.from_dict(config).deterministic())
    team.reset(np.random.default_rng(0))
    limit = human.fatigue_limit
    for action in optimum.get("actions") or []:
        team.step(action)
    if not team.finished:
        return None, limit
    return [list(point) for point in team.fatigue_trace], limit


def _optimum_lines(optimum: dict[str, Any] | None, note: str | None, stochastic: bool,
                   ) -> list[str]:
    """The report's paragraph on the exact team optimum."""
    if optimum is None:
        return [f"Exact team optimum: {markdown_text(note or 'none: not computed')} "
                "(no gap column)."]
    proof = "proven optimal" if optimum["optimal"] else (
        f"not proven optimal within {OPTIMUM_TIME_LIMIT:g} s; lower bound "
        f"{optimum['lower_bound']:.2f} t.u.")
    return [f"Exact team optimum: **{optimum['makespan']:.2f} t.u.** ({proof}; peak fatigue "
            f"{optimum['peak_fatigue']:.3f}; {optimum['nodes']} nodes searched); start order "
            f"{start_order(optimum['schedule'])} (h: human, r: robot)"
            + (". It is the optimum with deterministic (expected) task times; the episodes "
               "drew stochastic ones." if stochastic else "."),
            "The optimum chooses the human's tasks too: it is the best any team could do "
            "under these dynamics."]


def write_hrc_report(out: Path) -> Path:
    """``report.md``, ``summary.csv`` and Gantt charts from the trials in ``out``."""
    from hrc_asp.envs.gantt import save_gantt

    facts = json.loads((out / "hrc_study.json").read_text())
    config = facts["config"]
    seeds = tuple(config["seeds"])
    rows, ignored = recorded_results(out, seeds)
    trials = terminal_safe(str(out / "trials"))
    if not rows:
        raise StudyError(f"{terminal_safe(str(out))}: no HRC trial results in {trials}"
                         + (f" ({runner.ignored_note(ignored)})" if ignored else ""))
    if ignored:
        warnings.warn(f"{trials}: {runner.ignored_note(ignored)}", stacklevel=2)
    optimum = facts.get("optimum")
    table = summarize_hrc(rows, None if optimum is None else float(optimum["makespan"]))
    problem = load_problem(config["problem"])
    human = config["human_model"] or problem.human_options.get("model", "preference")
    rules = TeamRules.from_dict(config)
    gap = optimum is not None
    lines = [
        f"# Human-robot study: {markdown_text(problem.name)}, {markdown_text(str(human))} human",
        "",
        f"{len(seeds)} seeds; per seed the robot trained for {config['robot_steps']} steps on "
        f"`RobotAssist-v0` and the shared pair policy for {config['joint_steps']} steps "
        "(SuperSuit + MaskablePPO; steps of all agent slots together); "
        f"{config['episodes']} evaluation episodes per team and "
        f"seed ({'stochastic' if rules.stochastic else 'deterministic'} task times). "
        "Mean ± std over seeds of the per-seed means; unwanted is the share of assemblies "
        "the human judged unwanted; violations the share whose peak fatigue passed the "
        "human's limit; rests: times per episode the fatigue constraint stopped the team for "
        "a rest; conflicts: times per episode both picked the same task; gap: makespan minus "
        "the exact team optimum, the best *wanted* assembly, over every episode (an "
        "unwanted assembly can be quicker, so a gap can be negative).",
        "",
        rules.description(),
        "",
        *_optimum_lines(optimum, facts.get("optimum_note"), rules.stochastic),
        "",
        "| team | makespan [t.u.] |" + (" gap to optimum [t.u.] |" if gap else "")
        + " unwanted rate | fatigue violations | peak fatigue | rests | conflicts "
          "| invalid actions |",
        "|---|---|" + ("---|" if gap else "") + "---|---|---|---|---|---|",
    ]
    for r in table:
        lines.append(f"| {r['method']} | {r['makespan']:.2f} ± {r['makespan_std']:.2f} | "
                     + (f"{r['gap']:.2f} ± {r['gap_std']:.2f} | " if gap else "")
                     + f"{r['unwanted']:.2f} ± {r['unwanted_std']:.2f} | "
                     f"{r['violations']:.2f} ± {r['violations_std']:.2f} | "
                     f"{r['peak_fatigue']:.3f} ± {r['peak_fatigue_std']:.3f} | "
                     f"{r['rests']:.2f} ± {r['rests_std']:.2f} | "
                     f"{r['conflicts']:.2f} ± {r['conflicts_std']:.2f} | "
                     f"{r['invalid_actions']} |")
    # The Gantt charts: the first seed whose trial is recorded (its rows were read above).
    shown, record = next((s, r) for s in seeds
                         if (r := runner.vouched_record(_log(out, s))) is not None)
    lines += ["", f"Wall time: {facts['wall_time_s'] / 60:.1f} min for {facts['ran']} seed(s) "
              f"on {facts['jobs']} worker(s).", ""]
    if optimum is not None:
        trace, limit = optimum_fatigue(config, problem, optimum)
        _figure(save_gantt, out / "figures" / "gantt_optimum.png", optimum["schedule"],
                "exact team optimum (deterministic times)", trace, limit)
        lines += ["## Gantt chart of the exact team optimum", "",
                  "![exact team optimum](figures/gantt_optimum.png)", ""]
    lines += [f"## Gantt charts (seed {shown}, first evaluation episode)", ""]
    traces = record.get("fatigue_episode_0", {})
    limits = record.get("fatigue_limit_episode_0", {})
    for method in ("trained pair", "trained robot", "human alone"):
        schedule = record["gantt_episode_0"].get(method)
        if schedule is None:
            continue
        slug = method.replace(" ", "_")
        _figure(save_gantt, out / "figures" / f"gantt_{slug}.png", schedule, method,
                traces.get(method), limits.get(method))
        lines.append(f"![{method}](figures/gantt_{slug}.png)")
    text = "\n".join(lines) + "\n"
    write_atomically(out / "report.md", text)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(table[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(table)
    write_atomically(out / "summary.csv", buffer.getvalue())
    return out / "report.md"
