"""The replayed model as tables (atg_nodes, atg_edges, values), JSON and Graphviz DOT text.

Pure and deterministic: nodes sorted by aspect, edges by (aspect_from, action, aspect_to), the
value trace in step order, no timestamps -- the same table and reward give the same bytes.
"""

from __future__ import annotations

import json

import pyarrow as pa

from atglab.config_io import to_dict
from atglab.schemas import ATG_EDGES, ATG_NODES, VALUES
from learn._atg import Edge
from learn._replay import Replay


def _edges(result: Replay) -> list[Edge]:
    return [result.model.atg.edges[k] for k in sorted(result.model.atg.edges)]


def _nodes(result: Replay):
    return [result.model.atg.nodes[a] for a in sorted(result.model.atg.nodes)]


def tables(result: Replay) -> dict[str, pa.Table]:
    run_id, reward_fn, log = result.log.run_id, result.model.reward_name, result.log
    f = result.model.q.f
    nodes, edges = _nodes(result), _edges(result)
    return {
        "atg_nodes": pa.Table.from_pydict(
            {
                "run_id": [run_id] * len(nodes),
                "reward_fn": [reward_fn] * len(nodes),
                "aspect": [n.aspect for n in nodes],
                "first_step": [n.first_step for n in nodes],
                "visits": [n.visits for n in nodes],
            },
            schema=ATG_NODES,
        ),
        "atg_edges": pa.Table.from_pydict(
            {
                "run_id": [run_id] * len(edges),
                "reward_fn": [reward_fn] * len(edges),
                "aspect_from": [e.key[0] for e in edges],
                "action": [e.key[1] for e in edges],
                "aspect_to": [e.key[2] for e in edges],
                "n": [e.n for e in edges],
                "mu": [e.mu.tolist() for e in edges],
                "sigma": [e.sigma.reshape(-1).tolist() for e in edges],  # row-major
                "value": [f[e.key] for e in edges],
            },
            schema=ATG_EDGES,
        ),
        "values": pa.Table.from_pydict(
            {
                "run_id": [run_id] * log.n,
                "reward_fn": [reward_fn] * log.n,
                "step": list(range(log.n)),
                "aspect_from": log.aspect_before,
                "action": log.action,
                "aspect_to": log.aspect_after,
                "reward": result.rewards,
                "q": result.values,
            },
            schema=VALUES,
        ),
    }


def atg_json(result: Replay) -> str:
    """The whole graph, with every edge's stored rhos; one node or edge per line."""
    model, f = result.model, result.model.q.f
    head = {
        "run_id": result.log.run_id,
        "reward_fn": model.reward_name,
        "learner_config": to_dict(model.config),
    }
    nodes = [
        json.dumps({"aspect": n.aspect, "first_step": n.first_step, "visits": n.visits})
        for n in _nodes(result)
    ]
    edges = [
        json.dumps(
            {
                "aspect_from": e.key[0],
                "action": e.key[1],
                "aspect_to": e.key[2],
                "first_step": e.first_step,
                "n": e.n,
                "mu": e.mu.tolist(),
                "sigma": e.sigma.reshape(-1).tolist(),
                "value": f[e.key],
                "rhos": [r.tolist() for r in e.rhos],
            }
        )
        for e in _edges(result)
    ]
    return (
        json.dumps(head, sort_keys=True)[:-1]
        + ',\n "nodes": [\n  '
        + ",\n  ".join(nodes)
        + '\n ],\n "edges": [\n  '
        + ",\n  ".join(edges)
        + "\n ]\n}\n"
    )


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def _quote(text: str) -> str:
    return f'"{_escape(text)}"'


def atg_dot(result: Replay) -> str:
    """Graphviz DOT: nodes labelled with visits, edges with action, n, mean and value."""
    model, f = result.model, result.model.q.f
    lines = [
        "digraph ATG {",
        f"  label={_quote(f'run {result.log.run_id}, reward {model.reward_name}')};",
        "  node [shape=box];",
    ]
    for n in _nodes(result):
        label = f'"{_escape(n.aspect)}\\nvisits={n.visits}"'  # backslash-n: DOT line break
        lines.append(f"  {_quote(n.aspect)} [label={label}];")
    for e in _edges(result):
        mu = " ".join(f"{m:.3f}" for m in e.mu)
        label = f"{e.key[1]} n={e.n}" + (f" mu={mu}" if mu else "") + f" f={f[e.key]:.3g}"
        lines.append(f"  {_quote(e.key[0])} -> {_quote(e.key[2])} [label={_quote(label)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"
