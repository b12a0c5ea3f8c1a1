"""The budget of a tuning's search (`mca tune`, `mca study`'s tuned rows; docs/tuning.md): its
defaults and its checks, kept light so that the command line checks them before any import of
the search."""

from __future__ import annotations

from mca_cli.errors import InputError

# the default budget in evaluations: an adaptive candidate costs a map derivation (seconds) on top
DEFAULT_EVALUATIONS = {"classical": 400, "adaptive": 60}


def check_budget(evaluations, time_s) -> None:
    """A search budget checked: --evaluations a whole number >= 2, --time a positive finite number."""
    if evaluations is not None and (isinstance(evaluations, bool) or not isinstance(evaluations, int)
                                    or evaluations < 2):
        raise InputError(None, "--evaluations", f"expected a whole number >= 2, got {evaluations!r}")
    if time_s is not None and (isinstance(time_s, bool) or not isinstance(time_s, (int, float))
                               or not 0 < time_s < float("inf")):
        raise InputError(None, "--time", f"expected a positive number of seconds, got {time_s!r}")


def check_budget_searches(evaluations: int | None, n_free: int, option: str = "--evaluations") -> None:
    """A budget in evaluations that holds the start and at least one generation: a smaller one
    would only score the start (the search runs whole generations)."""
    from mca_cli.core.constrained_search import generation_size

    need = 1 + generation_size(n_free)
    if evaluations is not None and evaluations < need:
        raise InputError(None, option, f"{evaluations} would score only the start: a generation of the "
                         f"search is {need - 1} candidates for {n_free} free parameter(s), so give at least {need}")
