"""The package's layers, checked on its import graph (every ``import`` statement, function-level ones included).

Layers, lowest first; a module imports only from its own layer or lower ones, and siblings of one rank
(``audit`` and ``world``; ``sb3``, ``marl`` and ``datasets``) do not import each other:

    base -> core -> scenes -> {audit, world} -> envs -> policies -> bench -> {sb3, marl, datasets} -> cli

and the envs do not import the auditor (:data:`APART`): the gains that need it are chosen by the policies.

The top-level modules are placed as :data:`LAYERS` says: ``validation``, ``seeding`` and ``cli_args`` (leaves
that import nothing of the package but each other) are the base under the math core; ``plotting`` draws scenes
(scenes layer); ``registration``, ``formation_v0`` and the package's ``__init__`` (which registers the ids) are
env entry points (envs layer); ``cli`` dispatches to every command (the top). ``rantzer_envs.world`` is ranked
whether or not it exists yet. A new top-level module or sub-package fails :func:`test_every_module_has_a_layer`
until it is placed here.
"""

from __future__ import annotations

from test_package_hygiene import import_graph

#: ``(rank, layer, module prefixes)``: a module belongs to the layer of its longest matching prefix.
LAYERS: tuple[tuple[int, str, tuple[str, ...]], ...] = (
    (0, "base", ("rantzer_envs.validation", "rantzer_envs.seeding", "rantzer_envs.cli_args")),
    (1, "core", ("rantzer_envs.core",)),
    (2, "scenes", ("rantzer_envs.scenes", "rantzer_envs.plotting")),
    (3, "audit", ("rantzer_envs.audit",)),
    (3, "world", ("rantzer_envs.world",)),
    (4, "envs", ("rantzer_envs", "rantzer_envs.envs", "rantzer_envs.registration", "rantzer_envs.formation_v0")),
    (5, "policies", ("rantzer_envs.policies",)),
    (6, "bench", ("rantzer_envs.bench",)),
    (7, "sb3", ("rantzer_envs.sb3",)),
    (7, "marl", ("rantzer_envs.marl",)),
    (7, "datasets", ("rantzer_envs.datasets",)),
    (8, "cli", ("rantzer_envs.cli",)),
)


#: ``(importer, imported)`` layers kept apart although the order allows it.
APART = {("envs", "audit")}


def layer_of(module: str) -> tuple[int, str] | None:
    """``(rank, layer)`` of a module, or None when no prefix matches."""
    best: tuple[int, int, str] | None = None
    for rank, layer, prefixes in LAYERS:
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > best[0]):
                best = (len(prefix), rank, layer)
    return None if best is None else (best[1], best[2])


def violations(graph: dict[str, set[str]]) -> list[str]:
    """``"a (layer) -> b (layer)"`` for every import that goes up a layer or across to a sibling."""
    out = []
    for module, imported in sorted(graph.items()):
        here = layer_of(module)
        assert here is not None, module
        for target in sorted(imported):
            there = layer_of(target)
            assert there is not None, target
            up = there[0] > here[0] or (there[0] == here[0] and there[1] != here[1])
            if up or (here[1], there[1]) in APART:
                out.append(f"{module} ({here[1]}) -> {target} ({there[1]})")
    return out


def test_the_rule_sees_each_kind_of_violation() -> None:
    assert layer_of("rantzer_envs.world.sensing") == (3, "world")  # ranked before the package exists
    assert layer_of("rantzer_envs.cli_args") == (0, "base")  # not the cli's layer: longest prefix wins
    assert layer_of("rantzer_envs") == (4, "envs")
    assert layer_of("rantzer_envs.marl.torchrl_env") == (7, "marl")
    assert layer_of("numpy") is None
    graph = {
        "rantzer_envs.core.flow": {"rantzer_envs.validation"},
        "rantzer_envs.envs.nav.single": {"rantzer_envs.world.contacts", "rantzer_envs.core.flow"},
        "rantzer_envs.world.contacts": {"rantzer_envs.scenes.model"},
        "rantzer_envs.scenes.model": set(),
        "rantzer_envs.validation": set(),
    }
    assert violations(graph) == []
    graph["rantzer_envs.world.contacts"] = {"rantzer_envs.audit.index"}  # across: siblings
    graph["rantzer_envs.audit.index"] = set()
    graph["rantzer_envs.core.flow"] = {"rantzer_envs.envs.nav.single"}  # up
    graph["rantzer_envs.envs.nav.gains"] = {"rantzer_envs.audit.index"}  # down, but kept apart
    graph["rantzer_envs.marl.torchrl_env"] = {"rantzer_envs.sb3.make", "rantzer_envs.bench.api"}  # across, down
    graph["rantzer_envs.sb3.make"] = set()
    graph["rantzer_envs.bench.api"] = set()
    assert violations(graph) == [
        "rantzer_envs.core.flow (core) -> rantzer_envs.envs.nav.single (envs)",
        "rantzer_envs.envs.nav.gains (envs) -> rantzer_envs.audit.index (audit)",
        "rantzer_envs.marl.torchrl_env (marl) -> rantzer_envs.sb3.make (sb3)",
        "rantzer_envs.world.contacts (world) -> rantzer_envs.audit.index (audit)",
    ]


def test_every_module_has_a_layer() -> None:
    missing = [m for m in import_graph() if layer_of(m) is None]
    assert missing == []


def test_imports_follow_the_layer_order() -> None:
    assert violations(import_graph()) == []
