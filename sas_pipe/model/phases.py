"""The phase level (`--segments phases`): the demonstrator's controller phases as skills, a
phase too short to learn a policy over joined to its neighbour in the same segment.

This is the one place the level is built. select builds it from the tables it fits on
(`join_short_phases` over each table's steps per phase) and stores it in selection.json
(`PhaseLevel.to_json`); evaluate, refine and report read it back from there, so every stage
sees the same skills.

The rule. A skill is a run of consecutive phases of one segment (the phases' order: their
`phase_index`, the demonstrator's order). It is **short** when it ran fewer than `min_steps`
control steps (all its phases' visits summed) in more than half of the demonstrations in which
it ran. While a segment has a short skill and more than one skill, its first short skill joins
the next skill of the same segment, or the one before it when it is the segment's last. A
segment's skills never join another segment's: each segment starts from its own saved state
and ends at its own goal test. A segment all of whose phases join is one skill, named by all
its phases; a short segment stays short (nothing of its own to join).

A joined skill is named "segment.first+second+..." (`approach.square+creep`); its goal is
where the demonstrator ends its last phase, its horizon the sum of its phases' steps, its
index the first phase's. The minimum, `MIN_PHASE_STEPS`, is the segmenter's minimum segment
length (segment's `min_segment_steps`, 10 steps = 0.5 s at 20 Hz): no skill of the phase
level is shorter than a skill the segmenter may find.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

MIN_PHASE_STEPS = 10
JOIN = "+"


def segment_of(phase: str) -> str:
    """"grasp.reach" -> "grasp" (a name without a dot is a segment of that one phase);
    ValueError for an empty name or part, or one with the joiner in it."""
    seg, dot, name = phase.partition(".")
    if not seg or (dot and not name) or JOIN in phase:
        raise ValueError(f"a phase is named \"segment.phase\" (no {JOIN!r}), not {phase!r}")
    return seg


def joined_name(phases: Sequence[str]) -> str:
    """("approach.square", "approach.creep") -> "approach.square+creep"; one phase: its
    name."""
    if not phases:
        raise ValueError("a skill of the phase level has at least one phase")
    seg = segment_of(phases[0])
    if any(segment_of(p) != seg for p in phases):
        raise ValueError(f"cannot join phases of different segments ({', '.join(phases)})")
    if len(phases) == 1:
        return phases[0]
    if len(set(phases)) != len(phases) or any("." not in p for p in phases):
        raise ValueError(f"only distinct \"segment.phase\" names join, not {', '.join(phases)}")
    return f"{seg}." + JOIN.join(p.partition(".")[2] for p in phases)


@dataclass(frozen=True)
class PhaseLevel:
    """The skills of the phase level, in the demonstrator's order: each (name, its phases,
    its index: the first phase's phase_index)."""

    skills: tuple[tuple[str, tuple[str, ...], int], ...]
    min_steps: int = MIN_PHASE_STEPS

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _, _ in self.skills)

    def members(self, skill: str) -> tuple[str, ...]:
        for n, ph, _ in self.skills:
            if n == skill:
                return ph
        raise ValueError(f"no skill {skill!r} in the phase level ({', '.join(self.names)})")

    def index(self, skill: str) -> int:
        self.members(skill)
        return next(i for n, _, i in self.skills if n == skill)

    def segment(self, skill: str) -> str:
        return segment_of(self.members(skill)[0])

    def last_phase(self, skill: str) -> str:
        return self.members(skill)[-1]

    def skill_of(self, phase: str) -> str:
        """The skill a phase is part of."""
        for n, ph, _ in self.skills:
            if phase in ph:
                return n
        raise ValueError(f"phase {phase!r} is in no skill of the phase level")

    def first_of_segment(self, skill: str) -> bool:
        """Whether `skill` starts its segment (a chain of the level starts at one)."""
        seg = self.segment(skill)
        return next(n for n, ph, _ in self.skills if segment_of(ph[0]) == seg) == skill

    def steps(self, skill: str, phase_steps: Mapping[str, int]) -> int:
        """A skill's steps in one demonstration: its phases' steps summed (0 where absent)."""
        return sum(int(phase_steps.get(p, 0)) for p in self.members(skill))

    def to_json(self) -> dict:
        return {"min_steps": self.min_steps,
                "skills": [{"name": n, "phases": list(ph), "index": i}
                           for n, ph, i in self.skills]}

    @classmethod
    def from_json(cls, d: Mapping) -> PhaseLevel:
        try:
            skills = tuple((str(s["name"]), tuple(str(p) for p in s["phases"]), int(s["index"]))
                           for s in d["skills"])
            level = cls(skills, int(d["min_steps"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a phase level ({type(exc).__name__}: {exc})") from None
        for n, ph, _ in level.skills:
            if joined_name(ph) != n:
                raise ValueError(f"skill {n!r} is not named by its phases ({', '.join(ph)})")
        return level


def join_short_phases(phase_index: Mapping[str, int], steps: Sequence[Mapping[str, int]],
                      min_steps: int = MIN_PHASE_STEPS) -> PhaseLevel:
    """The phase level from the demonstrations: `phase_index` (phase -> its index, the
    demonstrator's order) and per demonstration its steps per phase (all visits; a phase it
    did not run is absent or 0). The rule is in the module docstring. ValueError (one line)
    for no demonstrations, a minimum below 1, a negative or non-whole step count, a phase not
    in `phase_index`, two phases with one index, or a segment whose phases are not
    consecutive in that order."""
    if not isinstance(min_steps, int) or isinstance(min_steps, bool) or min_steps < 1:
        raise ValueError(f"the minimum phase length must be a whole number >= 1, not "
                         f"{min_steps!r}")
    if not steps:
        raise ValueError("no demonstrations to build the phase level from")
    order = sorted(phase_index, key=lambda p: phase_index[p])
    if len(set(phase_index.values())) != len(order):
        raise ValueError("two phases share a phase_index")
    segs = [segment_of(p) for p in order]
    for i in range(1, len(segs)):
        if segs[i] != segs[i - 1] and segs[i] in segs[:i]:
            raise ValueError(f"the phases of segment {segs[i]!r} are not consecutive in the "
                             "phase order")
    for demo in steps:
        for p, n in demo.items():
            if p not in phase_index:
                raise ValueError(f"phase {p!r} has no phase_index")
            if isinstance(n, bool) or int(n) != n or n < 0:
                raise ValueError(f"phase {p!r} ran {n!r} steps: not a whole number >= 0")
    groups: list[list[str]] = [[p] for p in order]

    def short(g: list[str]) -> bool:
        counts = [sum(int(d.get(p, 0)) for p in g) for d in steps]
        ran = [c for c in counts if c > 0]
        return bool(ran) and 2 * sum(c < min_steps for c in ran) > len(ran)

    while True:
        k = next((i for i, g in enumerate(groups)
                  if short(g) and any(segment_of(h[0]) == segment_of(g[0])
                                      for j, h in enumerate(groups) if j != i)), None)
        if k is None:
            break
        seg = segment_of(groups[k][0])
        if k + 1 < len(groups) and segment_of(groups[k + 1][0]) == seg:
            groups[k:k + 2] = [groups[k] + groups[k + 1]]
        else:
            groups[k - 1:k + 1] = [groups[k - 1] + groups[k]]
    return PhaseLevel(tuple((joined_name(g), tuple(g), int(phase_index[g[0]])) for g in groups),
                      min_steps)
