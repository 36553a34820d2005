"""The quantifier-elimination facade: formula in, exact cells and an equivalent formula out.

>>> r = qe("forall x: x^2 + b*x + c > 0", variables=["b", "c"])
>>> r.formula
'b^2 - 4*c < 0'
>>> r.contains([{"b": 0, "c": 1}, {"b": 3, "c": 1}])
[True, False]
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from typing import Any, Callable, Mapping, Sequence

from .approx import approx_float
from .budget import Budget, seconds_text
from .cells import coerce_point, exact_number
from .cells import contains as cells_contain
from .cells import contains_float as cells_contain_float
from .collector import collector_paused
from .coverings import OpenCoverings
from .errors import BudgetExceededError, InvalidInputError, NotSupportedError
from .estimate import plane_guard
from .evaluation import InheritedTruth, Matrix, build_tree
from .flintbridge import (
    canonical,
    coefficients_in,
    degree_in,
    from_flint,
    main_level,
    make_context,
    to_flint,
)
from .formula import (
    FALSE,
    TRUE,
    And,
    Const,
    Formula,
    Or,
    Quantified,
    Rel,
    conj,
    evaluate_at,
    free_variables,
    parse_formula,
    to_text,
)
from .gauss import eliminate_linear
from .lifting import Cell, InvalidProjection, Lifter
from .monotone import MonotoneSplit, cylinder_beyond, deadline_for_cuts, formula_beyond
from .onesided import OneSidedBounds, free_extremes, keeps_pairs
from .options import Projection, QeOptions, answer_values
from .ordering import (
    MAX_PERMUTED,
    ProjectionMemo,
    block_orders,
    block_sotd_orders,
    brown_order,
    sotd_order,
    trailing_parameters,
)
from .output import Describer, output_cells, sample_entry, unbounded
from .poly import Poly
from .polyhedra import Polyhedron, linear_conjunction
from .preprocess import prenex, simplify, substitute_formula, to_nnf
from .projection import OPERATORS, BoxPruner, ProjectionSet, project
from .solution import solution_formula


@dataclass
class QeResult:
    """Exact answer of :func:`qe`: cells over the free variables and an equivalent formula."""

    free_variables: list[str]
    parameters: list[str]
    truth: bool | None
    cells: list[dict]
    formula: str | None
    formula_status: str
    stats: dict = field(default_factory=dict)
    input_formula: str = ""

    @property
    def empty(self) -> bool:
        """Whether the set is empty (a false sentence, or no true cell)."""
        return self.truth is False or (self.truth is None and not self.cells)

    def to_dict(self) -> dict:
        return {**asdict(self), "empty": self.empty}

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> QeResult:
        keys = QeResult.__dataclass_fields__
        return QeResult(**{k: d[k] for k in keys if k in d})

    def contains(self, points: Sequence[Mapping[str, Any]]) -> list[bool]:
        """Exact membership of rational points (strings and numbers read as exact decimals)."""
        if self.truth is not None:
            return [self.truth for _ in points]
        return cells_contain(self.cells, self.free_variables, points)

    def contains_float(self, points) -> Any:
        """Float membership for plotting: 1 inside, 0 outside, -1 too close to call."""
        return cells_contain_float(self.cells, self.free_variables, points)

    def instantiate(self, values: Mapping[str, Any], options: QeOptions | Mapping[str, Any] | None = None
                    ) -> QeResult:
        """Cells over the remaining variables once the leading parameters (or trailing ones, see
        :func:`instantiate`) take rational values."""
        return instantiate(self, values, options)


def _atoms(f: Formula) -> list[Rel]:
    from .formula import atoms

    return atoms(f)


# ---------------------------------------------------------------------------- main entry
def qe(formula: str | Formula, variables: Sequence[str] | None = None,
       parameters: Sequence[str] | None = None, options: QeOptions | Mapping[str, Any] | None = None,
       progress: Callable[[dict], None] | None = None) -> QeResult:
    """Eliminate the quantifiers of ``formula``; return the exact set of its free variables.

    When the signs of the projection factors do not separate true from false cells, the
    derivatives of the free-variable factors join the projection set and the decomposition is
    computed again (Brown's derivative augmentation), up to ``AUGMENTATION_ROUNDS`` times; the
    free cells of a new round take their truth from the round before where its tree decides them
    (:class:`InheritedTruth`); those cells are not lifted through the quantified levels again.
    """
    t0 = time.monotonic()
    with collector_paused(collect=True):
        res = _qe(formula, variables, parameters, QeOptions.coerce(options), progress, t0)
    # the collector's pass over the survivors, which the pause deferred to its end, is this call's cost
    res.stats["seconds_total"] = round(time.monotonic() - t0, 6)
    return res


def _qe(formula: str | Formula, variables: Sequence[str] | None, parameters: Sequence[str] | None,
        opts: QeOptions, progress: Callable[[dict], None] | None, t0: float) -> QeResult:
    """qe, with the derivative augmentation's rounds (``t0``: when the call began)."""
    memo = ProjectionMemo()  # every round projects the same matrix: its order choices are made once
    try:
        res, factors, tree = _solve(formula, variables, parameters, opts, progress, (), memo)
    except BudgetExceededError as e:
        # a step that got what was left of the budget names that remainder: the caller gave the whole
        if e.limit != "time_budget" or opts.time_budget is None or e.value == opts.time_budget:
            raise
        given = opts.time_budget
        seconds = seconds_text(given)
        if e.forecast:
            message = f"time_budget of {seconds} s would be exceeded: {e.forecast}"
        elif e.phase:
            message = f"time_budget of {seconds} s exceeded during {e.phase}"
        else:
            message = f"time_budget of {seconds} s exceeded: {e}"
        raise BudgetExceededError("time_budget", given, message, e.phase, e.forecast) from e
    extra: list[Poly] = []
    for _ in range(AUGMENTATION_ROUNDS):
        if res.formula is not None or not res.formula_status.startswith(_CLASH):
            break
        known = {str(p) for p in extra}
        new = [d for d in _derivatives(factors) if str(d) not in known]
        if not new:
            break
        extra += new
        again = QeOptions(**asdict(opts))
        if opts.time_budget is not None:
            again.time_budget = float(opts.time_budget) - (time.monotonic() - t0)
            if again.time_budget <= 0:
                res.formula_status += "; derivative augmentation ran out of time"
                break
        earlier = tree
        try:
            res, factors, tree = _solve(formula, variables, parameters, again, progress, tuple(extra), memo, tree)
        except BudgetExceededError:
            res.formula_status += "; derivative augmentation ran out of time"
            break
        finally:
            if earlier is not None and earlier is not tree:
                earlier.root.release()
        res.stats["derivatives_added"] = len(extra)
    if extra and res.formula is None and res.formula_status.startswith(_CLASH):
        res.formula_status += f"; {len(extra)} derivatives added did not separate them"
    if tree is not None:
        tree.root.release()
    return res


AUGMENTATION_ROUNDS = 3
_CLASH = "unavailable: a true and a false cell have the same signs"


def _derivatives(factors: list[tuple[int, Any]]) -> list[Poly]:
    """d f / d x_k for every free-variable projection factor f of level k and degree >= 2 in x_k."""
    out = []
    for level, f in factors:
        if degree_in(f, level - 1) >= 2:
            out.append(from_flint(f.derivative(f.context().names()[level - 1])))
    return out


def _solve(formula: str | Formula, variables: Sequence[str] | None, parameters: Sequence[str] | None,
           opts: QeOptions, progress: Callable[[dict], None] | None, extra: tuple[Poly, ...],
           memo: ProjectionMemo, inherit: InheritedTruth | None = None
           ) -> tuple[QeResult, list[tuple[int, Any]], InheritedTruth | None]:
    """One decomposition, with the polynomials ``extra`` added to the projection set; also returns
    the free-variable projection factors as (level, polynomial) and, when it has quantified levels,
    its free cells' truth for a refinement (``inherit`` is the one of an earlier round; ``memo`` holds
    the order candidates this elimination projected before)."""
    t0 = time.monotonic()
    budget = Budget(opts.time_budget, opts.cell_budget, start=t0)
    deadline = budget.deadline
    if opts.projection not in (*OPERATORS, "auto"):
        raise InvalidInputError(f"projection must be one of {[*OPERATORS, 'auto']}", opts.projection)
    f = parse_formula(formula) if isinstance(formula, str) else formula
    input_text = to_text(f)
    blocks, matrix = prenex(to_nnf(f))
    free = free_variables(f)
    params = list(parameters or [])
    order_given = list(variables or [])
    for name in params + order_given:
        if not isinstance(name, str) or not name.isidentifier():
            raise InvalidInputError(f"{name!r} is not a variable name", name)
    if len(set(params + order_given)) != len(params + order_given):
        raise InvalidInputError("a variable is listed twice in variables/parameters", params + order_given)
    bound = [v for _, vs in blocks for v in vs]
    clash = [v for v in params + order_given if v in bound]
    if clash:
        raise InvalidInputError(f"{clash} are quantified, so they cannot be free variables", clash)
    if variables is not None:
        missing = sorted(free - set(params) - set(order_given))
        if missing:
            raise InvalidInputError(f"variables {missing} occur free but are missing from the variable order",
                                    missing)
        rest = order_given
    t_pre = time.monotonic()
    eliminated: list[str] = []
    if opts.simplify:
        blocks, matrix, eliminated = eliminate_linear(blocks, matrix)
        bound = [v for _, vs in blocks for v in vs]
        matrix = simplify(matrix, set(params) | free | set(bound), deadline)
    if any(len(vs) > 1 for _, vs in blocks):
        blocks = block_orders(matrix, blocks)
        bound = [v for _, vs in blocks for v in vs]
    seconds_pre = round(time.monotonic() - t_pre, 6)
    quant_kinds = [kind for kind, vs in blocks for _ in vs]
    lin = linear_conjunction(matrix, quant_kinds) if opts.simplify else None  # the polyhedral route's relations
    heuristic: str | None = None
    candidates: dict[str, int] = {}
    choose_later = False  # the order is chosen between a monotone split's cuts
    trailing: list[str] = []  # parameters placed after the other free variables
    probed: dict[str, Any] = {}
    if params and not blocks and opts.parameter_position == "auto" and opts.simplify and lin is None:
        # (the polyhedral route takes any order)
        others = rest if variables is not None else brown_order(matrix, sorted(free - set(params)))
        placed = trailing_parameters(matrix, params, others, deadline)
        if placed is not None:
            trailing, probed = placed
            params = []

    def smallest_sotd() -> tuple[list[str], str, dict[str, Any]]:
        return sotd_order(matrix, params, rest, [*trailing, *bound], deadline, blocks[-1][0] if blocks else None,
                          memo, opts.cell_budget)

    if variables is None:
        names = sorted(free - set(params) - set(trailing))
        rest, heuristic, candidates = brown_order(matrix, names), "brown", {}
        # (open coverings project no whole set, so a projection's size cannot choose their order)
        if opts.simplify and 1 < len(names) and not isinstance(matrix, Const) and not opts.open_coverings \
                and lin is None:
            # a monotone split in the first parameter decomposes the set between its cuts, where the
            # parameter is bounded: there the bounding box prunes the candidates' projections (the
            # symbolic torque bound's vehicle: the same order, 3.3 -> 3.0 s of CPU in all)
            # (not when simplifying removed a free variable: the part between the cuts would not know it)
            choose_later = opts.monotone_split and bool(params) and set(names) <= free_variables(matrix) and \
                MonotoneSplit.of(matrix, blocks, params[0]) is not None
            if not choose_later:
                rest, heuristic, candidates = smallest_sotd()
    free_order = params + rest + trailing
    stats: dict[str, Any] = {"variable_order": free_order + bound, "heuristic": heuristic}
    if trailing:
        stats["parameters_last"] = trailing
        stats["plane_resultants_by_order"] = probed
        # an instance at the trailing parameters is decomposed anew, with the same answer options
        stats["decomposition_options"] = answer_values(opts)
    if eliminated:
        stats["eliminated_by_equations"] = eliminated
    if candidates:
        stats["order_candidates_sotd"] = candidates
    stats["seconds_preprocessing"] = seconds_pre
    order = free_order + bound
    nfree = len(free_order)

    if opts.open_coverings and not opts.full_dimensional_only:
        raise InvalidInputError("open_coverings needs full_dimensional_only (it decides sectors only)")
    if opts.full_dimensional_only and any(r.op not in ("<", ">", "!=") for r in _atoms(matrix)):
        raise NotSupportedError("full_dimensional_only needs a formula of strict inequalities (<, >, !=) only")

    if isinstance(matrix, Const) or not order:
        truth_const = matrix.value if isinstance(matrix, Const) else evaluate_at(matrix, {})
        return _constant_result(truth_const, free_order, params, input_text, stats, t0), [], None

    if lin is not None:
        return _polyhedral_result(lin, order, nfree, free_order, params, input_text, stats, t0,
                                  budget.checker("the polyhedral projection")), [], None
    split = MonotoneSplit.of(matrix, blocks, free_order[0]) if opts.monotone_split and nfree >= 2 else None
    if split is not None:
        done = _split_solve(split, free_order, params, opts, progress, extra, input_text, stats, budget, t0,
                            choose_later, memo)
        if done is not None:
            return (*done, None)
    if choose_later:  # no split after all: choose the order of the whole set
        rest, heuristic, candidates = smallest_sotd()
        free_order = params + rest + trailing
        order = free_order + bound
        stats.update(variable_order=order, heuristic=heuristic)
        if candidates:
            stats["order_candidates_sotd"] = candidates
    if opts.open_coverings:  # no projection of the whole set, so no block order to choose by one
        return _covering_result(matrix, order, nfree, quant_kinds, free_order, params, input_text, stats, budget,
                                t0), [], None
    if opts.simplify and any(1 < len(vs) <= MAX_PERMUTED for _, vs in blocks):
        # Brown's order within a block can be the costlier one (qepcad_app_forall_bx of classic.json without
        # Gauss elimination: forall b, x builds 14,088 cells in Brown's order x, b and 4,635 in b, x, whose sotd
        # is smaller); chosen once the free order is, for the set decomposed here (a monotone split's parts
        # choose their own)
        blocks, block_candidates = block_sotd_orders(matrix, free_order, blocks, deadline, memo, opts.cell_budget)
        bound = [v for _, vs in blocks for v in vs]
        order = free_order + bound
        stats["variable_order"] = order
        if block_candidates:
            stats["quantified_order_candidates_sotd"] = block_candidates

    innermost = blocks[-1][0] if blocks else None
    constrained = {"=", "!="} if innermost == "forall" else {"="}  # forall's constraint: a shared E != 0
    if not extra and opts.simplify and opts.projection in ("auto", "mccallum") \
            and not any(r.op in constrained for r in _atoms(matrix)):
        # the order search projected this very order (McCallum's projection, the same bounding box and
        # pair filter, no equational constraint to reduce it) and found its plane over the cell budget:
        # the decomposition's projection would be that one, and its estimate the same
        crowded = memo.crowded(to_text(matrix), order, innermost, nfree)
        if crowded is not None:
            raise BudgetExceededError(crowded.limit, crowded.value, str(crowded), crowded.phase, crowded.forecast)
    ctx = make_context(order)
    t_proj = time.monotonic()
    needless = BoxPruner.of(matrix, stats) if opts.simplify else None
    tried_operators = ["mccallum", "lazard"] if opts.projection == "auto" else [opts.projection]
    operators: list[str] = []
    projections: list[tuple[ProjectionSet, dict, Any, list[OneSidedBounds] | None]] = []
    pruned_in_box = []
    crowded = None
    for op in tried_operators:
        if needless is not None:
            needless.dropped = 0
        try:
            projections.append(_projected(matrix, order, nfree, quant_kinds, ctx, extra, op, opts, stats, budget,
                                          progress, needless))
        except BudgetExceededError as e:
            # Lazard's plane has McCallum's curves and the trailing coefficients' too: over the cell
            # budget it leaves McCallum's, which may fit; McCallum's over it leaves nothing smaller
            if e.limit != "cell_budget" or e.phase != "projection" or op != "lazard":
                raise
            crowded = e
            continue
        operators.append(op)
        pruned_in_box.append(needless.dropped if needless is not None else 0)
    if not projections:
        assert crowded is not None
        raise crowded
    chosen = 0
    if len(projections) > 1:
        # the smaller projection (sum of total degrees) builds fewer cells; McCallum's on a tie
        sotd = {op: p[0].sotd() for op, p in zip(operators, projections)}
        stats["projection_sotd"] = sotd
        chosen = min(range(len(operators)), key=lambda i: sotd[operators[i]])
    pset, atom_data, constraint, extremes = projections[chosen]
    operator = operators[chosen]
    stats["projection"] = operator
    if needless is not None:
        stats["factors_without_zeros_in_box"] = pruned_in_box[chosen]
    stats["seconds_projection"] = round(time.monotonic() - t_proj, 6)
    stats["projection_factors"] = pset.count()
    stats["projection_factors_per_level"] = {order[k - 1]: len(pset.levels[k]) for k in range(1, len(order) + 1)}

    bounds = _constant_bounds(matrix, order[0])
    pruned = pruned_in_box[chosen] > 0
    if bounds is not None:
        outside = pset.drop_rootless(*bounds, budget.checker("projection"))
        stats["level1_factors_outside_bounds"] = outside
        pruned = pruned or outside > 0
    open_set = all(r.op in ("<", ">", "!=") for r in _atoms(matrix)) and all(k == "exists" for k in quant_kinds)
    stats["open_set"] = open_set
    closed_set = nfree < len(order) and _closed_answer(matrix, blocks)
    quant = [None] * (nfree + 1) + [kind for kind, vs in blocks for _ in vs]  # quant[level]
    lifter = Lifter(pset, budget, sections=not opts.full_dimensional_only, progress=progress,
                    well_oriented=operator == "mccallum", box=needless)
    if constraint is not None:
        lifter.constraint = (len(order), constraint[2])
    if nfree < len(order):
        lifter.leaf_bounds = _constant_bounds(matrix, order[-1])
    bound_signs: tuple[dict[tuple[int, int], int], list[str]] | None = None
    if extremes is not None:
        masks: dict[tuple[int, int], int] = {}
        texts: list[str] = []
        for sides in extremes:
            paired = sides.paired()
            mine = {f.id: str(f.poly) for f in pset.levels[sides.n] if str(f.poly) in paired}
            lifter.extremes[sides.n] = {fid: paired[key] for fid, key in mine.items()}
            masks.update({(sides.n, fid): sides.allowed(key) for fid, key in mine.items()})
            texts += [to_text(sides.conjuncts[key]) for key in sorted(mine.values())]
        bound_signs = (masks, texts)
        stats["extreme_stacks"] = len(masks)
    # a refinement (derivative augmentation) can read its free cells' truth off this tree: quantified
    # levels, and every free stack whole (sections built)
    refinable = lifter.sections and nfree < len(order)
    if inherit is not None and not (refinable and inherit.bind(pset, order, operator, pruned)):
        inherit = None
    t_lift = time.monotonic()
    root = Cell(0, None, None, "root")
    try:
        compiled = Matrix(matrix, atom_data)
        build_tree(root, compiled, lifter, quant, len(order), nfree, open_set, inherit, closed_set)
        if nfree and opts.solution_formula and len(lifter.skipped) <= 400:
            # sections skipped by the open-set rule are false, but their sign vectors are
            # needed for a short formula: lift them now (they stay false)
            for sk in lifter.skipped:
                sk.truth = None
                build_tree(sk, compiled, lifter, quant, len(order), nfree, False, inherit)
    except InvalidProjection as e:
        root.release()
        # a reduced projection is only valid where its hypotheses hold: start again without it
        again = QeOptions(**{**asdict(opts), **e.fallback})
        if budget.deadline is not None:
            again.time_budget = budget.remaining()
        res, factors, anew = _solve(formula, variables, parameters, again, progress, extra, memo, inherit)
        note = f"{e}; recomputed with " + ", ".join(f"{k}={v!r}" for k, v in e.fallback.items())
        res.stats.setdefault("recomputed", []).insert(0, note)
        if "equational_constraints" in e.fallback:
            res.stats["equational_constraint"] = f"not used: {e}; recomputed with the full projection"
        return res, factors, anew
    except BaseException:
        root.release()
        raise
    stats["seconds_lifting"] = round(time.monotonic() - t_lift, 6)
    stats["cells_built"] = lifter.cells
    if lifter.closure_true:
        stats["sections_true_by_closure"] = lifter.closure_true
    if lifter.rootless_stacks:
        stats["leaf_stacks_decided_by_rootless_factors"] = lifter.rootless_stacks
    if inherit is not None:
        stats["free_cells_inherited"] = inherit.cells

    if nfree == 0:
        value = bool(root.truth)
        root.release()
        return _constant_result(value, free_order, params, input_text, stats, t0), [], None
    tree: InheritedTruth | None = None
    try:
        t_out = time.monotonic()
        describe = Describer(pset, order)
        cells = output_cells(root, nfree, describe, opts.merge, free_order)
        stats["seconds_cells"] = round(time.monotonic() - t_out, 6)
        formula_text: str | None = None
        status = "not requested"
        if opts.solution_formula:
            t_f = time.monotonic()
            if progress:
                progress({"phase": "formula", "level": nfree, "cells": lifter.cells})
            check = budget.checker("the solution formula")
            formula_text, status = solution_formula(root, pset, nfree, describe.text, check, bound_signs)
            if opts.full_dimensional_only and formula_text is not None:
                status = "exact on the full-dimensional cells only (full_dimensional_only)"
            stats["seconds_formula"] = round(time.monotonic() - t_f, 6)
        stats["cells_true"] = len(cells)
        stats["seconds_total"] = round(time.monotonic() - t0, 6)
        truth = None
        if not cells and not opts.full_dimensional_only:
            formula_text, status = "false", "exact"  # no cell is true: the set is empty
        free_factors = [(lvl, f.poly) for lvl in range(1, nfree + 1) for f in pset.levels[lvl]]
        tree = InheritedTruth(root, pset, order, nfree, operator, pruned) if refinable else None
        return QeResult(free_order, params, truth, cells, formula_text, status, stats, input_text), free_factors, tree
    finally:
        if tree is None:  # a refinement inherits nothing from it
            root.release()


def _split_solve(split: MonotoneSplit, free_order: list[str], params: list[str], opts: QeOptions,
                 progress: Callable[[dict], None] | None, extra: tuple[Poly, ...], input_text: str, stats: dict,
                 budget: Budget, t0: float, choose_order: bool, memo: ProjectionMemo
                 ) -> tuple[QeResult, list[tuple[int, Any]]] | None:
    """The set of a formula monotone in its leading variable (:mod:`cad.monotone`): the decomposition
    between the cuts, and the cylinder over the p-free part's beyond the upper cut; None when no
    upper cut is found in time (the caller decomposes the whole set). With ``choose_order`` the
    decomposition between the cuts chooses the order after the parameters, and the rest follows it."""
    t_cut = time.monotonic()
    sentences = 0

    def decide(sentence: Formula, deadline: float | None) -> bool:
        nonlocal sentences
        sentences += 1
        left = None if deadline is None else deadline - time.monotonic()
        if left is not None and left <= 0:
            raise BudgetExceededError("time_budget", left, "the cuts of a monotone parameter ran out of time")
        return bool(qe(sentence, options={"time_budget": left, "solution_formula": False}).truth)

    stopped: list[str] = []
    cuts = split.cuts(decide, deadline_for_cuts(budget.deadline), stopped=stopped)
    var = split.var
    info: dict[str, Any] = {"variable": var, "grows_with": "+" if split.direction > 0 else "-",
                            "sentences": sentences, "seconds_cuts": round(time.monotonic() - t_cut, 6)}
    if stopped:
        info["stopped"] = stopped
    if cuts is None:
        stats["monotone_split"] = {**info, "used": False}
        return None
    lo, hi = cuts
    info.update(used=True, empty_through=None if lo is None else str(lo), constant_from=str(hi))
    sub = QeOptions(**asdict(opts))
    if budget.deadline is not None:
        sub.time_budget = budget.remaining()
    between, factors, _ = _solve(split.between(lo, hi), None if choose_order else free_order[len(params):], params,
                                 sub, progress, extra, memo)
    # the part between the cuts chose the quantifier blocks' orders (and with choose_order the free one,
    # its heuristic too): its stats say which
    stats = {k: v for k, v in stats.items() if k != "variable_order" and not (choose_order and k == "heuristic")}
    if choose_order:
        free_order = list(between.free_variables)
    rest_opts = QeOptions(**asdict(sub))
    if budget.deadline is not None:
        rest_opts.time_budget = budget.remaining()
    built = int(between.stats.get("cells_built", 0))
    if opts.cell_budget is not None:
        rest_opts.cell_budget = max(1, opts.cell_budget - built)
    rest, _, _ = _solve(split.rest_formula(), free_order[1:], [], rest_opts, progress, (), memo)
    info["cells_built_beyond"] = int(rest.stats.get("cells_built", 0))
    cells = cylinder_beyond(var, hi, split.direction, rest.cells, opts.merge)
    cells = between.cells + cells if split.direction > 0 else cells + between.cells
    formula = formula_beyond(var, hi, split.direction, between.formula, rest.formula)
    exact = between.formula_status == "exact" and rest.formula_status == "exact"
    status = "exact" if exact else f"{between.formula_status}; beyond the cut: {rest.formula_status}"
    out = {**between.stats, **stats, "monotone_split": info, "cells_built": built + info["cells_built_beyond"],
           "cells_true": len(cells), "seconds_total": round(time.monotonic() - t0, 6)}
    closure = sum(int(part.stats.get("sections_true_by_closure", 0)) for part in (between, rest))
    if closure:
        out["sections_true_by_closure"] = closure
    if not cells and not opts.full_dimensional_only:
        formula, status = "false", "exact"
    return QeResult(free_order, params, None, cells, formula, status, out, input_text), factors


def _covering_result(matrix: Formula, order: list[str], nfree: int, quant_kinds: list[str], free_order: list[str],
                     params: list[str], input_text: str, stats: dict, budget: Budget, t0: float) -> QeResult:
    """The full-dimensional cells (a sentence's truth) by open coverings (:mod:`cad.coverings`)."""
    if any(kind != "exists" for kind in quant_kinds):
        raise NotSupportedError("open_coverings needs a formula whose quantifiers are all exists")
    t_cov = time.monotonic()
    search = OpenCoverings(matrix, order, nfree, budget)
    if nfree == 0:
        truth = search.decide()
        stats["open_coverings"] = dict(search.stats)
        return _constant_result(truth, free_order, params, input_text, stats, t0)
    cells = search.cells()
    stats["open_coverings"] = {**search.stats, "polynomials": len(search.polys),
                               "seconds": round(time.monotonic() - t_cov, 6)}
    stats["cells_true"] = len(cells)
    stats["seconds_total"] = round(time.monotonic() - t0, 6)
    status = "unavailable: open coverings give cells only (exact on the full-dimensional cells only)"
    return QeResult(free_order, params, None, cells, None, status, stats, input_text)


def _projected(matrix: Formula, order: list[str], nfree: int, quant_kinds: list[str], ctx: Any,
               extra: tuple[Poly, ...], operator: str, opts: QeOptions, stats: dict, budget: Budget,
               progress: Callable[[dict], None] | None, needless: BoxPruner | None
               ) -> tuple[ProjectionSet, dict, Any, list[OneSidedBounds] | None]:
    """The projection set of the matrix's factors under ``operator``, the atoms' factor ids, the
    equational constraint used (None when none is) and, for free trailing levels, their one-sided
    bounds whose same-side pairs were left out (None when none were: no extreme stacks)."""
    pset, atom_data = ProjectionSet.of_atoms(matrix, ctx, len(order))
    added: set[str] = set()
    for p in extra:  # derivatives from an earlier round: projection factors, not atoms
        for g, _ in to_flint(p, ctx).factor()[1]:
            if not g.is_constant():
                c = canonical(g)
                pset.add(c, "derivative")
                added.add(str(c))  # a derivative's roots end no interval: it has no side
    constraint = None
    pair_filter: Callable[[int, Any, Any], bool] | None = None
    discriminant_filter = None
    extremes = None
    if len(order) > nfree and quant_kinds[-1] == "exists":
        one_sided = OneSidedBounds.of(matrix, ctx, needless, added)
        if len(one_sided):
            stats["one_sided_bounds"] = len(one_sided)
            pair_filter = one_sided.keeps
    elif len(order) == nfree and isinstance(matrix, And):
        # a free last variable: its stacks become extreme stacks (cad.onesided), and those of the level
        # below it when level n does not involve that variable
        bounded = free_extremes(matrix, ctx, needless, [f.poly for f in pset.levels[len(order)]], added)
        if bounded:
            stats["one_sided_bounds"] = sum(len(b) for b in bounded)
            pair_filter, extremes = keeps_pairs(bounded), bounded
    if opts.equational_constraints and len(order) > max(nfree, 1):
        constraint = _equational_constraint(matrix, order, ctx, pset, quant_kinds[-1], budget.deadline)
    if isinstance(constraint, str):
        stats["equational_constraint"] = constraint
        constraint = None
    if constraint is not None:
        rel, keys, _ = constraint
        stats["equational_constraint"] = to_text(rel)
        n_top = len(order)

        sided = pair_filter

        def pair_filter(level: int, f: Any, g: Any) -> bool:
            # McCallum's reduced projection, Lazard-style (Nair, Davenport, Sankaran): at the level
            # of the constraint only resultants with it; the lifting checks it is never nullified
            if sided is not None and not sided(level, f, g):
                return False
            return level != n_top or str(f) in keys or str(g) in keys

        def discriminant_filter(level: int, f: Any) -> bool:
            return level != n_top or str(f) in keys
    before_plane = plane_guard(opts.cell_budget, nfree, len(order), Matrix(matrix, atom_data), needless,
                               budget.checker("projection"))
    project(pset, budget.deadline, progress, check=budget.checker("projection"), pair_filter=pair_filter,
            discriminant_filter=discriminant_filter, needless=needless, operator=operator, before_plane=before_plane)
    return pset, atom_data, constraint, extremes


def _polyhedral_result(rels: list[Rel], order: list[str], nfree: int, free_order: list[str], params: list[str],
                       text: str, stats: dict, t0: float, check: Callable[[], None]) -> QeResult:
    """An existential conjunction of linear relations: exact Fourier-Motzkin projection onto the
    free variables, and its cylindrical cell read off the facets (no CAD of the arrangement)."""
    t_p = time.monotonic()
    full = Polyhedron.from_relations(rels, order)
    P = full.project(nfree, check)
    stats["method"] = "polyhedral"
    if nfree == 0:
        stats["seconds_polyhedral"] = round(time.monotonic() - t_p, 6)
        return _constant_result(not P.empty, free_order, params, text, stats, t0)
    cells = P.cylindrical_cells(check)
    stats["seconds_polyhedral"] = round(time.monotonic() - t_p, 6)
    stats["facets"] = 0 if P.empty else len(P.rows)
    stats["equations"] = 0 if P.empty else len(P.equations)
    stats["cells_true"] = len(cells)
    stats["seconds_total"] = round(time.monotonic() - t0, 6)
    return QeResult(free_order, params, None, cells, to_text(P.formula()), "exact", stats, text)


def _equational_constraint(matrix: Formula, order: list[str], ctx: Any, pset: ProjectionSet, kind: str,
                           deadline: float | None = None) -> tuple[Rel, set[str], frozenset[int]] | str | None:
    """An equational constraint of the innermost block in the last variable, all of whose irreducible
    factors contain it and have no curtain: (relation, factor texts, factor ids at the last level);
    a reason when the only candidates have curtains.

    For ``exists`` it is an equation of the top-level conjunction. For ``forall`` it is the dual
    (forall y: phi is not exists y: not phi): a polynomial E such that every conjunct mentioning the
    last variable is a disjunction with the disjunct E != 0 (an implication E = 0 implies psi).
    Off the zeros of E those conjuncts hold, so the truth over a sector of E's stack is that of the
    other conjuncts; on E's sections the signs of the other factors are invariant under McCallum's
    reduced projection exactly as for the equation E = 0 of the negated matrix.
    """
    n = len(order)
    last = order[-1]
    rels: list[Formula] = list(matrix.args) if isinstance(matrix, And) else [matrix]
    context = [c for c in rels if last not in free_variables(c)]  # the matrix is quantifier-free
    if kind == "exists":
        cands = [r for r in rels if isinstance(r, Rel) and r.op == "=" and r.poly.degree(last) >= 1]
        if not cands or len(rels) < 2:
            return None
    else:
        cands = _dual_constraints(rels, last)
        if not cands:
            return None
    reason = None
    for r in sorted(cands, key=lambda r: (r.poly.degree(last), r.poly.degree(), len(r.poly.terms))):
        _, facs = to_flint(r.poly, ctx).factor()
        polys = [canonical(g) for g, _ in facs if not g.is_constant()]
        if not polys or any(main_level(g) != n for g in polys):
            continue
        if any(_has_curtain(g, n, deadline, context) for g in polys):
            reason = (f"not used: {to_text(r)} vanishes identically in {last} over some real point "
                      "(or that was not decided in time)")
            continue
        ids = []
        for g in polys:
            lvl_id = pset.add(g)
            assert lvl_id is not None
            ids.append(lvl_id[1])
        return r, {str(g) for g in polys}, frozenset(ids)
    return reason


def _dual_constraints(conjuncts: list[Formula], last: str) -> list[Rel]:
    """The relations E != 0 (E in ``last``) that are a disjunct of every conjunct mentioning ``last``."""
    common: dict[str, Rel] | None = None
    for c in conjuncts:
        if last not in free_variables(c):
            continue
        args = c.args if isinstance(c, Or) else (c,)
        mine = {str(a.poly): a for a in args
                if isinstance(a, Rel) and a.op == "!=" and a.poly.degree(last) >= 1}
        common = mine if common is None else {k: v for k, v in common.items() if k in mine}
        if not common:
            return []
    return [Rel(r.poly, "=") for r in (common or {}).values()]


def _has_curtain(g: Any, n: int, deadline: float | None, context: Sequence[Formula] = ()) -> bool:
    """Whether g vanishes identically in x_n over some real point where the ``context`` holds (all
    its coefficients in x_n have a common real zero there), decided by a small closed QE problem;
    True when undecided in time.

    The context is the conjuncts without x_n: where one of them fails the matrix is false and decided
    below x_n, so that fibre is never lifted (the lifting still checks every fibre it lifts).
    """
    coeffs = [from_flint(c) for c in coefficients_in(g, n - 1).values()]
    if any(c.is_constant() for c in coeffs):
        return False
    system = conj([*(Rel(c, "=") for c in coeffs), *context])
    names = sorted({v for c in coeffs for v in c.variables()} | free_variables(system))
    budget = 5.0 if deadline is None else min(5.0, max(0.0, (deadline - time.monotonic()) / 10))
    try:
        sub = qe(Quantified("exists", tuple(names), system) if names else system,
                 options={"time_budget": budget, "solution_formula": False})
    except BudgetExceededError:
        return True
    return bool(sub.truth)


def _closed_answer(matrix: Formula, blocks: Sequence[tuple[str, Sequence[str]]]) -> bool:
    """Whether the free variables' set is closed: every relation is non-strict (<=, >=, =), and every
    existential variable lies in a closed interval by the matrix's constant bounds (projecting a closed
    set along a compact interval keeps it closed; a universal quantifier intersects closed sets)."""
    if not all(r.op in ("<=", ">=", "=") for r in _atoms(matrix)):
        return False
    for kind, vs in blocks:
        if kind != "exists":
            continue
        for v in vs:
            b = _constant_bounds(matrix, v)
            if b is None or b[0] is None or b[1] is None:
                return False
    return True


def _constant_bounds(matrix: Formula, var: str) -> tuple[Fraction | None, Fraction | None] | None:
    """Closed interval for ``var`` implied by the relations c*var + d op 0 of a top-level conjunction."""
    rels = matrix.args if isinstance(matrix, And) else (matrix,)
    lo: Fraction | None = None
    hi: Fraction | None = None
    for r in rels:
        if not isinstance(r, Rel) or r.op not in ("<", "<=", ">", ">=", "=") or r.poly.variables() != {var}:
            continue
        if r.poly.degree(var) != 1:
            continue
        co = r.poly.coefficients(var)
        c = co[1].constant_value()
        d = co.get(0, Poly()).constant_value() if 0 in co else Fraction(0)
        root = -d / c
        op = r.op if c > 0 else {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "=": "="}[r.op]
        if op in ("<", "<=", "="):
            hi = root if hi is None or root < hi else hi
        if op in (">", ">=", "="):
            lo = root if lo is None or root > lo else lo
    if lo is None and hi is None:
        return None
    return lo, hi


def _constant_result(truth: bool, free_order: list[str], params: list[str], text: str, stats: dict,
                     t0: float) -> QeResult:
    stats["seconds_total"] = round(time.monotonic() - t0, 6)
    if not free_order:
        return QeResult([], params, truth, [], "true" if truth else "false", "exact", stats, text)
    cells = []
    if truth:
        cells = [{"dimension": len(free_order),
                  "conditions": [unbounded(v) for v in free_order],
                  "sample": [{"var": v, "exact": "0", "approx": 0.0} for v in free_order]}]
    return QeResult(free_order, params, None, cells, "true" if truth else "false", "exact", stats, text)


# ---------------------------------------------------------------------------- instantiation
def instantiate(res: QeResult, values: Mapping[str, Any],
                options: QeOptions | Mapping[str, Any] | None = None) -> QeResult:
    """Restrict a result to given values of its leading free variables, without a new decomposition;
    values of parameters the order put last (``stats["parameters_last"]``) are substituted into the
    input (with every value fixed before) and the instance decomposed anew, with the options the
    result was computed with and the budgets of ``options``: no cell of a trailing variable is a cell
    of the others once it is fixed."""
    from .formula import parse_formula as _pf

    names = res.free_variables
    given = list(values)
    trailing = [v for v in res.stats.get("parameters_last") or [] if v in names]
    fixed = {v: exact_number(x, v) for v, x in (res.stats.get("instantiated") or {}).items()}
    leading = [v for v in given if v not in trailing]
    if leading and len(leading) < len(given) and set(leading) == set(names[: len(leading)]):
        # leading values restrict, then the trailing ones decompose the instance anew
        return instantiate(instantiate(res, {v: values[v] for v in leading}, options),
                           {v: values[v] for v in given if v in trailing}, options)
    if given and set(given) <= set(trailing):
        point = {v: exact_number(values[v], v) for v in given}
        left = [v for v in trailing if v not in point]
        opts = {**res.stats.get("decomposition_options", {}), **_budgets(options)}
        # the parameters not given stay last, where they were cheap
        instance = qe(substitute_formula(_pf(res.input_formula), {**fixed, **point}),
                      [v for v in names if v not in point], options=opts)
        instance.stats["instantiated"] = {v: str(x) for v, x in {**fixed, **point}.items()}
        instance.stats["decomposed_anew"] = "the parameters follow the other variables in the order"
        if left:
            instance.stats["parameters_last"] = left
            instance.stats["decomposition_options"] = res.stats.get("decomposition_options", {})
        instance.input_formula = res.input_formula
        return instance
    lead = names[: len(given)]
    if set(given) != set(lead):
        also = f", or some of the trailing parameters {trailing}" if trailing else ""
        raise InvalidInputError(f"instantiate needs values for the leading free variables (here {lead}, in "
                                f"order){also}; got {given}", given)
    point = {v: exact_number(values[v], v) for v in lead}
    rest = names[len(lead):]
    from .cells import condition_holds

    cells: list[dict] = []
    for cell in res.cells:
        prefix: list[tuple[str, Fraction]] = []
        ok = True
        for cond in cell["conditions"][: len(lead)]:
            if not condition_holds(cond, point[cond["var"]], tuple(prefix)):
                ok = False
                break
            prefix.append((cond["var"], point[cond["var"]]))
        if not ok:
            continue
        conds = [_substitute_condition(c, point) for c in cell["conditions"][len(lead):]]
        placed = _instantiated_sample(conds, point, rest)
        if placed is None:
            continue  # its closed interval closes at these values with an open end: nothing of it is left
        sample, flat = placed
        dim = sum(1 for c in conds if c.get("equals") is None) - flat
        cells.append({"dimension": dim, "conditions": conds, "sample": sample})
    formula = res.formula
    if formula is not None and res.formula_status.startswith("exact"):
        from .formula import normalize_atoms
        from .preprocess import simplify as simplify_formula

        # constant atoms fold away, and relations merge: an instance reads as simply as a fresh answer
        formula = to_text(simplify_formula(normalize_atoms(substitute_formula(_pf(formula), point)), set(rest)))
    truth = None
    if not rest:
        truth = bool(cells)
    stats: dict[str, Any] = {"instantiated": {**{v: str(x) for v, x in fixed.items()},
                                              **{v: str(point[v]) for v in lead}}}
    for key in ("parameters_last", "decomposition_options"):  # a later instantiation still decomposes anew
        if key in res.stats:
            stats[key] = res.stats[key]
    return QeResult(rest, [], truth, cells if rest else [], formula, res.formula_status, stats, res.input_formula)


def _budgets(options: QeOptions | Mapping[str, Any] | None) -> dict[str, Any]:
    """The budgets among ``options`` (the rest of an instance's options are its result's)."""
    given = asdict(options) if isinstance(options, QeOptions) else dict(options or {})
    return {k: given[k] for k in ("time_budget", "cell_budget") if given.get(k) is not None}


def _substitute_condition(cond: dict, point: Mapping[str, Fraction]) -> dict:
    from .formula import parse_polynomial

    def root(b: Mapping[str, Any]) -> dict:
        out = dict(b)
        out["poly"] = str(parse_polynomial(b["poly"]).substitute(point))
        return out

    out = dict(cond)
    for key in ("lower", "upper", "equals"):
        b = cond.get(key)
        if b is None:
            continue
        kind = next((k for k in ("max", "min") if k in b), None)
        out[key] = root(b) if kind is None else {kind: [root(e) for e in b[kind]], "approx": b.get("approx")}
    return out


def _instantiated_sample(conds: list[dict], point: Mapping[str, Fraction], names: list[str]
                         ) -> tuple[list[dict], int] | None:
    """A sample point of an instantiated cell (exact where the earlier coordinates are rational) and the
    number of its intervals that the values closed to a point (a polyhedral cell's closed ends meet:
    y in [x, 1] at x = 1); None when such an interval is empty (an end open there)."""
    from .algebraic import between, compare
    from .cells import bound_value, condition_holds, root_value

    prefix: list[tuple[str, Fraction]] = []
    sample = []
    exact_ok = True
    flat = 0
    for cond in conds:
        v = cond["var"]
        if not exact_ok:
            sample.append({"var": v, "exact": None, "approx": None})
            continue
        pre = tuple(prefix)
        if cond.get("equals") is not None:
            r = root_value(cond["equals"], v, pre)
            if r is None:
                exact_ok = False
                sample.append({"var": v, "exact": None, "approx": None})
                continue
            cond["equals"]["approx"] = approx_float(r)  # the bound at this cell's own sample point
            sample.append(sample_entry(v, r))
            if isinstance(r, Fraction):
                prefix.append((v, r))
            else:
                exact_ok = False
            continue
        lo = bound_value(cond["lower"], v, pre) if cond.get("lower") else None
        hi = bound_value(cond["upper"], v, pre) if cond.get("upper") else None
        for key, val in (("lower", lo), ("upper", hi)):
            if cond.get(key) is not None:
                cond[key]["approx"] = None if val is None else approx_float(val)
        if lo is not None and hi is not None and compare(lo, hi) >= 0:
            # (between() has no point strictly inside an interval whose ends meet)
            if compare(lo, hi) > 0 or (isinstance(lo, Fraction) and not condition_holds(cond, lo, pre)):
                return None
            flat += 1
            sample.append(sample_entry(v, lo))
            if isinstance(lo, Fraction):
                prefix.append((v, lo))
            else:
                exact_ok = False  # (polyhedral bounds are rational over rational values: not met so far)
            continue
        x = between(lo, hi)
        sample.append(sample_entry(v, x))
        prefix.append((v, x))
    return sample, flat


__all__ = ["qe", "QeOptions", "QeResult", "Projection", "brown_order", "instantiate", "conj", "TRUE", "FALSE", "Or",
           "Quantified", "coerce_point"]
