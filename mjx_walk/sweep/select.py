"""Choosing rows of a sweep and rebuilding their configs: ``--where`` expressions, best/worst by a
metric, and a row's config (the base config + its swept values + its seed), as ``view`` uses them.

A chosen walker's config is the manifest's ``base_config`` + its swept values
(:func:`~mjx_walk.sweep.spec.apply_values`, which knows the sweep's derived names such as
``scenario.target_speed``) + ``scenario.seed = seed``, simulated as walker offset 0 so that its
PRNG seed is exactly ``seed``.
"""

from __future__ import annotations

import ast
import json
import math

from mjx_walk import configio
from mjx_walk.config import Config
from mjx_walk.errors import UserError
from mjx_walk.sweep.spec import apply_values


class SelectError(UserError):
    """A choice of rows that cannot be made (unknown column, no such walker, bad expression)."""


_ALLOWED = (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub, ast.UAdd,
            ast.Compare, ast.Eq, ast.NotEq, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.In, ast.NotIn,
            ast.BinOp, ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Mod, ast.Pow, ast.Name, ast.Load,
            ast.Constant, ast.Call, ast.Tuple, ast.List, ast.IfExp)
_FUNCS = {"abs": abs, "min": min, "max": max, "isnan": lambda x: x is None or x != x}
WHERE_MAX_CHARS = 1000  # the --where language is bounded: its size ...
WHERE_MAX_NODES = 300


def _number(x) -> float:
    """An arithmetic operand as a float (so that no operation can grow without bound)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise TypeError(f"not a number: {x!r}")  # a missing metric (None) or a string
    try:
        return float(x)
    except OverflowError:  # an int literal beyond float's range
        return math.inf if x > 0 else -math.inf


def _arith(op):
    """... and its arithmetic is float arithmetic: 10**10**10 is inf at once, not a hang; 1/0 is inf."""
    def f(a, b):
        a, b = _number(a), _number(b)
        try:
            r = op(a, b)
        except ZeroDivisionError:
            return math.nan if a == 0 or a != a else math.copysign(math.inf, a)
        except OverflowError:
            return math.inf
        return math.nan if isinstance(r, complex) else r
    return f


_OPS = {ast.Add: ("_add", _arith(lambda a, b: a + b)), ast.Sub: ("_sub", _arith(lambda a, b: a - b)),
        ast.Mult: ("_mul", _arith(lambda a, b: a * b)), ast.Div: ("_div", _arith(lambda a, b: a / b)),
        ast.Mod: ("_mod", _arith(lambda a, b: a % b)), ast.Pow: ("_pow", _arith(lambda a, b: a ** b))}
_OP_FUNCS = dict(_OPS.values())


class _FloatOps(ast.NodeTransformer):
    """a OP b -> _op(a, b) (float arithmetic), -a -> _sub(0, a)."""

    def visit_BinOp(self, node):
        self.generic_visit(node)
        if type(node.op) not in _OPS:
            return node  # refused by the whitelist
        name = _OPS[type(node.op)][0]
        return ast.copy_location(ast.Call(func=ast.Name(id=name, ctx=ast.Load()),
                                          args=[node.left, node.right], keywords=[]), node)


def _short(expr: str) -> str:
    return expr if len(expr) <= 80 else expr[:77] + "..."


def compile_where(expr: str, columns) -> callable:
    """A row predicate from a Python-like expression over column names (dotted names allowed).

    Bounded: at most ``WHERE_MAX_CHARS`` characters and ``WHERE_MAX_NODES`` syntax nodes, and
    arithmetic in floats, so no expression can take long or use much memory on any row.
    """
    columns = set(columns)
    if len(expr) > WHERE_MAX_CHARS:
        raise SelectError(f"--where: the expression has {len(expr)} characters; at most {WHERE_MAX_CHARS}")
    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError as e:
        raise SelectError(f"--where {_short(expr)!r}: {e.msg}") from e
    except (MemoryError, RecursionError, ValueError):
        raise SelectError(f"--where {_short(expr)!r}: too deeply nested") from None
    n_nodes = sum(1 for _ in ast.walk(tree))
    if n_nodes > WHERE_MAX_NODES:
        raise SelectError(f"--where: the expression has {n_nodes} syntax nodes; at most {WHERE_MAX_NODES}")
    mangled = {}

    class Dotted(ast.NodeTransformer):
        def visit_Attribute(self, node):
            parts = []
            n = node
            while isinstance(n, ast.Attribute):
                parts.append(n.attr)
                n = n.value
            if not isinstance(n, ast.Name):
                raise SelectError(f"--where {_short(expr)!r}: unsupported expression")
            name = ".".join([n.id, *reversed(parts)])
            key = mangled.setdefault(name, f"_c{len(mangled)}")
            return ast.copy_location(ast.Name(id=key, ctx=ast.Load()), node)

        def visit_Name(self, node):
            if node.id in _FUNCS or node.id in ("True", "False", "None"):
                return node
            key = mangled.setdefault(node.id, f"_c{len(mangled)}")
            return ast.copy_location(ast.Name(id=key, ctx=ast.Load()), node)

    tree = ast.fix_missing_locations(Dotted().visit(tree))
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED):
            raise SelectError(f"--where {_short(expr)!r}: {type(node).__name__} is not allowed")
        if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in _FUNCS):
            raise SelectError(f"--where {_short(expr)!r}: only {', '.join(_FUNCS)} may be called")
    tree = ast.fix_missing_locations(_FloatOps().visit(tree))
    unknown = sorted(n for n in mangled if n not in columns)
    if unknown:
        raise SelectError(f"--where {_short(expr)!r}: unknown column(s) {', '.join(unknown)}; columns: "
                        + ", ".join(sorted(columns)))
    code = compile(tree, "<where>", "eval")

    def pred(row):
        ns = {**_FUNCS, **_OP_FUNCS}
        ns.update({key: row.get(name) for name, key in mangled.items()})
        try:
            return bool(eval(code, {"__builtins__": {}}, ns))  # noqa: S307 (names/ops whitelisted)
        except (TypeError, ValueError, ArithmeticError):  # e.g. None < 0.1 for a missing metric
            return False

    return pred


def _metric_key(row, metric):
    v = row.get(metric)
    bad = v is None or (isinstance(v, float) and math.isnan(v))
    return (bool(row.get("fell", False)), math.inf if bad else float(v))


def select_rows(rows: list[dict], *, walker=(), best=None, worst=None, where=None,
                metric="speed_err_rms", limit=4) -> list[dict]:
    """Choose rows: ``where`` filters first; then ``walker`` ids, or ``best``/``worst`` by ``metric``."""
    if not (walker or best or worst or where):
        raise SelectError("choose walkers of the sweep with --walker ID, --best N, --worst N or --where EXPR")
    pool = rows
    if where:
        pred = compile_where(where, set().union(*(r.keys() for r in rows)))
        pool = [r for r in rows if pred(r)]
        if not pool:
            raise SelectError(f"--where {where!r} matches none of the {len(rows)} rows")
    chosen: list[dict] = []
    if walker:
        by_id = {int(r["walker"]): r for r in pool}
        missing = [w for w in walker if w not in by_id]
        if missing:
            raise SelectError(f"no walker(s) {', '.join(map(str, missing))} in the sweep"
                            + (" (after --where)" if where else "")
                            + f"; ids range {min(by_id, default='-')}..{max(by_id, default='-')}")
        chosen += [by_id[w] for w in walker]
    if best or worst:
        if metric not in set().union(*(r.keys() for r in pool)):
            raise SelectError(f"--metric {metric!r} is not a column of the sweep's rows")
        ranked = sorted(pool, key=lambda r: _metric_key(r, metric))
        if best:
            chosen += ranked[:best]
        if worst:
            chosen += ranked[::-1][:worst]
    if not chosen:  # --where alone
        chosen = pool[:limit]
    seen, out = set(), []
    for r in chosen:
        if int(r["walker"]) not in seen:
            seen.add(int(r["walker"]))
            out.append(r)
    return out


def swept_names(manifest: dict, row: dict) -> list[str]:
    """Dotted names of a row's swept values: the manifest's "axes", else config leaves."""
    names = manifest.get("axes")
    if names:
        return [n if isinstance(n, str) else n["name"] for n in names]
    leaves = set(configio.field_names(Config))
    return [k for k in row if k in leaves and k != "scenario.seed"]


def _decode(cfg, name: str, value):
    """A stored axis value as the config takes it (non-scalar values are stored as JSON text)."""
    if not isinstance(value, str):
        return value
    try:
        if isinstance(configio.get_path(cfg, name), str):
            return value
    except configio.ConfigError:
        pass
    try:
        return json.loads(value)
    except ValueError:
        return value


def row_config(manifest: dict, row: dict, sets=()):
    """One sweep row's config: base_config + swept values + scenario.seed = row seed (+ --set)."""
    try:
        cfg = configio.from_dict(Config, manifest["base_config"])
        values = {}
        for name in swept_names(manifest, row):
            if name not in row:
                raise SelectError(f"walker {row.get('walker')}: row has no column {name!r} (a swept name)")
            values[name] = _decode(cfg, name, row[name])
        cfg = apply_values(cfg, values)  # knows the sweep's derived names
        if row.get("seed") is not None:
            cfg = configio.replace_path(cfg, "scenario.seed", int(row["seed"]))
        if sets:
            cfg = configio.from_dict(Config, configio.apply_overrides(configio.to_dict(cfg), sets, Config))
    except (configio.ConfigError, ValueError, TypeError) as e:
        raise SelectError(f"walker {row.get('walker')}: config error: {e}") from e
    return cfg
