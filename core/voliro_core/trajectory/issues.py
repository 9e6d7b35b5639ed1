"""Problems found in a trajectory, by parsing or by validation against the vehicle.

Every problem is one `TrajectoryIssue` naming the keyframe (0-based index into the file's
keyframes / data rows, header excluded) or ``None`` for file-level problems, the field, a
message, and the limit broken (``None`` for plain format errors). Parsing raises
`TrajectoryError` carrying every issue found at once; validation returns the list.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

# A 100k-sample file with one systematic problem must not produce a megabyte of errors.
MAX_ISSUES_PER_KIND = 50


@dataclass(frozen=True)
class TrajectoryIssue:
    """One problem. ``index``: 0-based keyframe index (CSV data row, JSON/YAML list entry),
    None for file-level problems; ``t_s``: trajectory time of a sampled problem, if any."""

    index: int | None
    field: str
    message: str
    limit: str | None = None
    t_s: float | None = None

    def __str__(self) -> str:
        where = "file" if self.index is None else f"keyframe {self.index}"
        when = "" if self.t_s is None else f" (t = {self.t_s:.3f} s)"
        lim = "" if self.limit is None else f" [limit: {self.limit}]"
        return f"{where}{when}: {self.field}: {self.message}{lim}"


class TrajectoryError(ValueError):
    """A trajectory could not be built; ``issues`` lists every problem found."""

    def __init__(self, issues: list[TrajectoryIssue]) -> None:
        self.issues = list(issues)
        shown = "; ".join(str(i) for i in self.issues[:5])
        more = f" (+{len(self.issues) - 5} more)" if len(self.issues) > 5 else ""
        super().__init__(f"invalid trajectory: {shown}{more}")


class IssueCollector:
    """Collects issues, keeping at most MAX_ISSUES_PER_KIND per (field, limit) kind and
    appending one summary issue per kind that overflowed."""

    def __init__(self, max_per_kind: int = MAX_ISSUES_PER_KIND) -> None:
        self.max_per_kind = max_per_kind
        self._issues: list[TrajectoryIssue] = []
        self._counts: Counter[tuple[str, str | None]] = Counter()

    def add(
        self,
        index: int | None,
        field: str,
        message: str,
        limit: str | None = None,
        t_s: float | None = None,
    ) -> None:
        kind = (field, limit)
        self._counts[kind] += 1
        if self._counts[kind] <= self.max_per_kind:
            self._issues.append(TrajectoryIssue(index, field, message, limit, t_s))

    def __bool__(self) -> bool:
        return bool(self._counts)

    def __len__(self) -> int:
        """Issues added so far, including those beyond the per-kind cap."""
        return sum(self._counts.values())

    def issues(self) -> list[TrajectoryIssue]:
        out = list(self._issues)
        for (field, limit), n in self._counts.items():
            if n > self.max_per_kind:
                out.append(
                    TrajectoryIssue(
                        None,
                        field,
                        f"{n - self.max_per_kind} more problems of this kind not listed "
                        f"({n} in total)",
                        limit,
                    )
                )
        return out

    def raise_if_any(self, sort: bool = True) -> None:
        """Raise TrajectoryError with every issue, file-level first then by keyframe."""
        if self:
            issues = self.issues()
            if sort:
                issues.sort(key=lambda i: (i.index is not None, i.index or 0))
            raise TrajectoryError(issues)
