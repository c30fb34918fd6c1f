"""The control unit of the GA datapath (section 3.3): states, conditions and transitions.

The paper's control unit is "a One-Hot encoded state machine with multiple paths through the state
diagram, one for each major operation". This table is its specification: ``rtl/control.py`` builds
the one-hot machine from it, and the tests replay it against the golden GA (:func:`expected_path`).

Each state lists its exits in priority order as ``(condition, next state)``; a condition is a
conjunction of condition names, a leading ``!`` negating one; with no exit true the state holds.
Conditions are computed by the datapath (``rtl/line_engine.py``):

``start``       a line is to be matched (IDLE)
``paper``       the configuration's algorithm is the paper's (a constant)
``sweep``       the segment GA starts with the disparity sweep (a constant)
``created``     create-gene delivered the citizen(s) the state needs
``issued``      every citizen of the round has entered the fitness module
``collected``   every cost of the round has come out of the fitness module
``finish``      stop now: early-stop threshold, last generation, or (segment) stalled
``all_visited`` every citizen of the generation has been selected or reproduced
``good``        the citizen being visited is good
``r_valid``     the Rnd100 draw of this state was taken this cycle
``r_below``     that draw is below the state's probability (crossover or mutation)
``op_done``     the operator of this state is done (paper: its child is in the gene bank; segment
                UPDATE: the elite has its new genes and costs)
``emitted``     the disparity of the line has been sent out
"""

from __future__ import annotations

from .rng import RND100, RND256

__all__ = ["STATES", "CONDITIONS", "TRANSITIONS", "next_state", "exit_conditions", "expected_path"]

STATES = (
    "IDLE",      # wait for a line
    "CREATE",    # paper: create the initial citizens
    "EVAL",      # send every citizen of the round into the fitness module
    "WAIT",      # collect the costs
    "CHECK",     # paper: early stop / last generation?
    "SELECT",    # paper: visit the citizens, keep the good ones, draw Rnd100 for a bad one
    "CROSS",     # paper: crossover of a bad citizen
    "MUTTEST",   # paper: second Rnd100 draw: mutation or insertion
    "MUTATE",    # paper: mutation of a bad citizen
    "INSERT",    # paper: insertion of a new citizen
    "SWEEP",     # segment: constant citizens, one per disparity level, the block match
    "BASECREATE",  # segment without sweep: a create-gene citizen as the block match
    "BASE",      # segment: evaluate the elite (the seed or the block match)
    "MUTANTS",   # segment: build, evaluate and select the mutants of one generation
    "UPDATE",    # segment: the elite takes the selected genes; stop?
    "OUT",       # send the line's disparity out
)

CONDITIONS = ("start", "paper", "sweep", "created", "issued", "collected", "finish", "all_visited",
              "good", "r_valid", "r_below", "op_done", "emitted")

TRANSITIONS = {
    "IDLE": [("start paper", "CREATE"), ("start !paper sweep", "SWEEP"),
             ("start !paper !sweep", "BASECREATE")],
    "CREATE": [("created", "EVAL")],
    "EVAL": [("issued", "WAIT")],
    "WAIT": [("collected paper", "CHECK"), ("collected !paper", "UPDATE")],
    "CHECK": [("finish", "OUT"), ("", "SELECT")],
    "SELECT": [("all_visited", "EVAL"), ("good", "SELECT"), ("r_valid r_below", "CROSS"),
               ("r_valid !r_below", "MUTTEST")],
    "CROSS": [("op_done", "SELECT")],
    "MUTTEST": [("r_valid r_below", "MUTATE"), ("r_valid !r_below", "INSERT")],
    "MUTATE": [("op_done", "SELECT")],
    "INSERT": [("op_done", "SELECT")],
    "SWEEP": [("collected", "BASE")],
    "BASECREATE": [("created", "BASE")],
    "BASE": [("collected finish", "OUT"), ("collected !finish", "MUTANTS")],
    "MUTANTS": [("issued", "WAIT")],
    "UPDATE": [("finish", "OUT"), ("op_done", "MUTANTS")],
    "OUT": [("emitted", "IDLE")],
}


def _holds(condition: str, values: dict) -> bool:
    for lit in condition.split():
        neg = lit.startswith("!")
        if bool(values[lit.lstrip("!")]) == neg:
            return False
    return True


def next_state(state: str, values: dict) -> str:
    """The state after ``state`` when the conditions have ``values`` (a dict of name -> bool)."""
    for condition, target in TRANSITIONS[state]:
        if _holds(condition, values):
            return target
    return state


def exit_conditions(state: str, target: str, constants: dict) -> dict:
    """Condition values that take ``state`` to ``target``: the first exit to ``target`` whose
    literals can hold with ``constants`` (``paper``, ``sweep``) while every earlier exit fails."""
    for condition, t in TRANSITIONS[state]:
        if t != target:
            continue
        values = {c: False for c in CONDITIONS}
        values.update(constants)
        ok = True
        for lit in condition.split():
            name = lit.lstrip("!")
            want = not lit.startswith("!")
            if name in constants and constants[name] != want:
                ok = False
            values[name] = want if name not in constants else constants[name]
        if ok and next_state(state, values) == target:
            return values
    raise ValueError(f"no exit from {state} to {target} with {constants}")


def expected_path(result, k: int, cfg, collapse: bool = True) -> list:
    """The sequence of major states the engine passes through for row k of a golden LineResults.

    Paper GA: CREATE, then per generation EVAL WAIT CHECK, and for each bad citizen the operator
    the golden trace shows (crossover, mutation or insertion); segment GA: SWEEP or BASECREATE, BASE,
    then MUTANTS WAIT UPDATE per generation; OUT at the end. Self-loops collapse (a state appears once
    per visit, so consecutive good citizens make one SELECT) unless ``collapse`` is false, when
    SELECT appears once per visited citizen.
    """
    path = []
    if cfg.algorithm == "paper":
        trace = iter(result.trace[k]) if result.trace is not None else None
        path.append("CREATE")
        if trace is not None:
            for _ in range(cfg.population * cfg.n_genes):
                next(trace)
        gens = int(result.generations[k])
        for g in range(gens):
            path += ["EVAL", "WAIT", "CHECK"]
            if g == gens - 1:
                break
            costs = result.citizen_costs[k, g]
            for c in range(cfg.population):
                path.append("SELECT")
                if costs[c] <= cfg.good_threshold:
                    continue
                kind, raw, _ = next(trace)
                assert kind == RND100
                if (raw * 100) >> 8 < cfg.p_crossover:
                    path.append("CROSS")
                    next(trace), next(trace)
                    continue
                path.append("MUTTEST")
                kind, raw, _ = next(trace)
                if (raw * 100) >> 8 < cfg.p_mutation:
                    path.append("MUTATE")
                    next(trace), next(trace), next(trace)
                else:
                    path.append("INSERT")
                    for _ in range(cfg.n_genes):
                        kind, _, _ = next(trace)
                        assert kind == RND256
            path.append("SELECT")  # all visited: back to EVAL
    else:
        path.append("SWEEP" if cfg.init_sweep else "BASECREATE")
        path.append("BASE")
        for _ in range(int(result.generations[k])):
            path += ["MUTANTS", "WAIT", "UPDATE"]
    path.append("OUT")
    if not collapse:
        return ["IDLE"] + path + ["IDLE"]
    return [s for i, s in enumerate(path) if i == 0 or s != path[i - 1]]
