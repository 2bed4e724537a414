"""No measured figure in these documents goes untagged: a number with a unit of time or memory, a
per cent, a speed-up ("37x", "3.2×", "35 times") or a count of the solvers' work ("264 steps",
"400 k instructions") must be a `<!--fig ...-->` figure (tests/doc_figures.py), lie in a section a
command writes from its data file, or be one of the few figures below that nothing measures (a
goal, a tolerance, an input, a setting, a closed form). The code's docstrings and comments carry
none at all (history and measurements belong in docs/), but for the same kinds of figure that
nothing measures. This is how the rule "every measured figure comes from a committed data file"
keeps holding when the text is edited.

docs/paper/README.md is not scanned: `contractile paper` writes all of it from
docs/paper/cases.json, and tests/test_paper_report.py holds it to that file word for word.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize

from doc_figures import FIGURE, ROOT

DOCUMENTS = ("README.md", "docs/validation.md", "docs/tradeoff/README.md", "docs/reduced.md", "docs/extremes.md",
             "docs/model.md", "docs/theory.md", "docs/fmu.md", "docs/architecture.md", "docs/control.md", "docs/system.md",
             "docs/sweep.md", "docs/fullfield.md", "docs/sweep/README.md")

# Sections a command writes from its data, with the test that holds them to it.
GENERATED = (
    ("<!-- tests by kind", "<!-- end of the generated tables -->"),  # tests/validation_tables.py
    ("<!-- rung tables", "<!-- end of the rung tables -->"),  # tests/validation_tables.py, docs/tradeoff/rungs.json
    ("<!-- extremes: begin -->", "<!-- extremes: end -->"),  # docs/data/extremes.json, test_extremes_table
)

# time, memory, per cent, length, stress, field and angle; a speed-up: x written against its number
# ("37x"), × with or without a space ("3.2×", "3.2 ×"; not a product of sizes, "24 × 24"), "35 times"
UNIT = r"(?:\s?(?:%|ms|µs|s|min|minutes|h|hours|MB|GB|kB|MiB|GiB|mm|µm|Pa|kPa|MPa|MV/m|V/m|°)|x|\s?×(?!\s?\d)|\stimes\b)"
# a plain count of the solvers' work ("264 steps", "400 k instructions", "4–6 Newton iterations")
COUNT = (r"\s*(?:k\s+)?(?:Newton\s+)?(?:steps?|iterations?|(?:residual\s+)?evaluations?|factori[sz]ations?|instructions?"
         r"|pivots?|solves|cases)\b")
NUMBER = r"(?<![\w.^/−-])[−+-]?\d[\d,.]*(?:e[−+-]?\d+)?(?:\s?[–…-]\s?[−+-]?\d[\d,.]*)?"
MEASURE = re.compile(NUMBER + r"(?:" + UNIT + r"(?![\w²³/])|" + COUNT + r")")

# Not measured: each phrase, as the text writes it, with the figure inside it.
ALLOWED = {
    "README.md": [
        "(goals: 3 and 20 min)",  # the suite's time goals (the brief's)
        "within 0.3 % of its mesh-converged value",  # the reference's tolerance (reference_build.TOLERANCE)
        "inputs set every 1 ms step",  # the loop benchmark's protocol
        "a 1 ms step in a median",  # the sheet FMU's loop protocol (benchmarks/fmu_sheet.py)
        "within 1 % (peak) and 2 % (t90)",  # the default build's documented tolerance
        "one 3 s run at 1 ms steps",  # the system run's inputs
        "per 20 ms sample",  # the controller's sample time
        "steps of 10 ms or less", "at CS 10 ms",  # the recommendation's setting
    ],
    "docs/validation.md": [
        # the sheet rung's documented tolerances (contractile/tolerances.py), issue 31's goals
        "the steady peak within 1 %", "within 2 % of the peak at every point", "within 2 % of the radius",
        "1 %, 1° and 3 %",  # the documented tolerances the tests hold
        "(tolerances 0.01 and 3 %)", "are 0.01, 0.01 and 3 %", "0.005, 0.005 and\n2 %", "its τ is within 3 %",
        # the time measures' documented tolerances (contractile/tolerances.py)
        "(goal 3 %)",
        "radial 12 MV/m (", "passive 30° spiral", "activated 75° spiral", "on spiral 45°)",
        "(radial at 12 MV/m, spiral 60° at 12 MV/m)",
        # the scenes' inputs
        "(goal: 1°)",  # the goal
    ],
    "docs/tradeoff/README.md": [
        "Co-Simulation at ≤ 10 ms",  # the recommendation's setting
        "(CS 10 ms;", "from 100 ms after the step",  # the FMU's communication steps (settings)
        "(over 76.5 % of the", "(contractile/tolerances.py: 0.01, 0.01, 3 %)",  # t90's condition threshold, the tolerances
        "at CS 10 ms", "(CS 10 ms)", "CS 100 ms", "the first communication point past 90 %",
        "at most 600 s", "under 1 ms",  # the trade's settings (RERUN_LIMIT_S, the time floor)
        "t63 = 0 when the step's instantaneous part already passes 63 %",
        "sampled every 10 ms", "at 1, 10 and 100 ms steps", "every 1 ms",  # the protocols' sampling
        "(spiral fibers at 75°)", "12 MV/m: circumferential, radial, and the spirals at 15°, 60° and 75°",
        "(spiral 45°, fiber field on)", "(spiral 45°)",
        # the scenes' inputs
        "a twist under 0.1°",  # the twist's floor (a setting)
    ],
    "docs/reduced.md": [
        "peak within 1 % (largest", "centerline within 2 % of the peak (largest", "peak position within 2 % (largest",
        "not the goal's 0.1 s", "at the resolutions that meet 1 %", "(the goal: 0.5 %)", "(the goal: 0.02)",  # issue 31's goals
        "at 1 % of the pressure",  # the load path's start
        "5.9 % above Hencky's",  # two closed forms' ratio
        "holds the ratio at 2 to 10 %",  # the test's bound
        "Richardson recovers IDAS to 0.3 %",  # the test's bound
        "10 % growth to η̄/4", "5 % growth to η̄/10",  # time schedules
        "started at 10 % of the pressure", "starts at 1 %",
        "beyond the 1 % goal", "passes 90 %",
        "up to 16 % above its height",  # the test's range
        "converged to 0.1 % in N", "steady < 5 ms", "transient < 50 ms", "that meets 1 %",
        "steady < 20 ms", "transient < 200 ms",  # issue 4's goals
        "300 samples (10 ms)",  # the sampling
        "further down than up at 10 Pa",  # the suction's input
        "far short (spiral 45°)", "(spiral 45°, N = 40)",  # the scene
        "at 10, 100 and 500 Pa",  # the test's inputs
        "closed-form pressure maximum, 917.67 Pa at",  # a closed form (the cap's pressure maximum)
        "2.5760566 mm at 100 Pa", "maximum of 939.59 Pa", "height of 11.74 mm",
        # the classical solution (tests/classical_membrane.py), pinned by the tests
    ],
    "docs/extremes.md": [
        "η̄ = 1e-4 and 1e4 s", "η̄ = 1e-4 s", "1 ms steps", "η̄ = 1e4 s",  # the corners' inputs
        "(goals 5x and 10 %;",  # the FMU loop's goals
        "≥ 1e-6 Pa, with the reason",  # the input rule (contractile/inputs.py)
        "20 MV/m gives its own answer",  # the scene's input (an unclamped field)
        "% at 10 Pa, is of order",  # the suction's input
    ],
    "docs/model.md": [
        "less than 0.2 %",  # the test's bound
        "(100 Pa circle, 50 Pa rectangle)",  # the shapes' default inputs
    ],
    "docs/theory.md": [
        "by more than 5 %",  # the definition of a poorly conditioned crossing time (quantities.POOR_CONDITION)
        "more than 0.2 %", "relaxation time to 1 %", "0.25 s", "(0.5 s)", "(3.5 s, 12 η̄ after the step)",
        "63 % and 90 %", "capped at 5 % of", "at 5 % of the load", "in 0.5 % steps", "grow by 10 % per", "1/√2, h = Δt/η̄",
        "≤ 0.3 % on the peak", "within 1 % of the full field",  # settings, inputs and goals of the method
        "1 % of the pressure",
        "0.1–1 % above the atmosphere", "within 1 % of 1",  # the pneumatic supply's range (§9.7)
        "lost 5 % of itself",  # the FMU's margin check (MARGIN_LOSS)
        "T0 = 2.39 kPa at 10 MV/m and 3.44 kPa at 12 MV/m", "(4.16 kPa at 10 MV/m with Table 1",
        "lies within 1.42 times the distance",  # SDIRK2's second base: a closed form of its γ, not measured
        "That is 10.66 MV/m with Table 1", "= 15.5 MV/m (",
        # closed forms computed in the text from Table 1
        "(939.6 Pa for the isotropic disc)",
        # the classical solution's pressure maximum (tests/classical_membrane.py)
        "pinned disc inflated by 100 Pa", "at 10 MV/m, meets it on purpose", "| 10 kPa | > 0 |",
        "disc of radius R = 10 mm (diameter 20 mm), H = 0.5 mm | pinned rim | 100 Pa |",
        "L × W = 40 mm (along x) × 30 mm (along y), H = 0.5 mm", "free | 50 Pa |", "ρ = R/10 = 1 mm",
        # the scenes' inputs and geometry (§6)
        "| 90° |", "0 ≤ α ≤ 90°; the paper uses 15°, 30°, 45°, 60°, 75°", "(α = 90°)",
        # the fiber directions' definitions
        "| 100 Pa | Fig. 2", "fiber 12 MV/m |", "| matrix 10 MV/m |", "matrix 8 MV/m", "fiber 10 MV/m",
        "50 Pa, fiber 10 MV/m there", "matrix 10 MV/m, nominal mode", "the 100 Pa bias", "(field 0–12 MV/m",
        # the catalog's loads
        "1e-6 Pa, where a membrane has no stiffness", "refuse p < 1e-6 Pa",
        # the input rule (contractile/inputs.py)
    ],
    "docs/fmu.md": [
        # the sheet FMU's loop protocol and the real time a step has (benchmarks/fmu_sheet.py), the rung's goal
        "set every 1 ms\nstep", "within the 1 ms of real time", "for its 1 % goal",
        "mean ≤ 8 µs", "median ≤ 6 µs", "≤ 3x the median", "≤ 5x the median",  # issue 33's goals
        "within 1 % of the full field on the peak and 2 % on t90",  # the default build's tolerance
        "0.005, 0.005 and 2 %",  # the default build's tolerances on the time measures
        "the fiber sine at 1 ms", "The fiber sine at 1 ms", "host's loop at 1 ms",  # the loop's protocols
        "from a table at 0.5 s", "a 0.2 s step across",  # the example's and the recovery test's inputs
        "whose internal step is 1 ms",  # the container's setting
        "Pa, 1, 1, s, 1, 1, m, m",  # the parameters' units
        "runs 0–3 s at a step of 1 ms",  # the default experiment, the benchmark's
        "about 1e-3 at 1 ms",  # the bound at a 1 ms step
        "lost 5 % of itself", "lose 5 % of itself", "within 5 % of the current state's",  # MARGIN_LOSS
        "at 1 % of the scene's pressure",  # the load path's start
        "hold it to 10 % after every", "within 10 % at every",  # the margin tests' bound
        "mean ≤ 8 µs", "median ≤ 6 µs", "≤ 3x the median", "≤ 5x the median", "≤ 1 µs for the cap",  # issue 33's
        "Reading the outputs ≤ 10 % of a step",  # the loop's goals (benchmarks/fmu.py)
        "over 0.5 s, in Co-Simulation at 1 ms and 10 ms", "at the same 1 ms step",  # the loop tests' inputs
        ">= 1e-6 Pa |", "below 1e-6 Pa (no stiffness",  # the input rule (contractile/inputs.py)
        "the margin at 5 MV/m",  # the test's input field (tests/test_fmu.py)
    ],
    "docs/control.md": [
        "a 0.25 s lag",  # the example plant's input
        "for 2.8 mm (within 0.2 %)", "within 1 % of the RTI's RMS",  # the tests' bounds
        "default N = 10, h = 20 ms", "horizon 0.2 s (N = 10 at 20 ms)",  # the controller's settings
        "stepped by fmpy every 20 ms", "within the 20 ms sample", "than the 20 ms sample",
        "at 0.5, 1.5, 2.5 and 3.5 s", "of the 1.5 s step", "+20 % pressure at 2 s", "At 2 s the FMU's pressure",
        # the reference's and the disturbance's inputs
        "the error 0.5 s after it", "0.5 s on)", "0.5 s after the step", "after 1 s", "after the first second",
        # the scoring windows (demo.SETTLE_S, the first second)
        "| < 2 % |", "both < 2 %", "< 2 %; the noise", "back under 2 % of the span", "(required: 2 %)",
        "against ≤ 1 ms", "against ≤ 5 ms",  # the goals
        "within 1 % of the move", "On a 10 ms grid over 0.6 s",  # the transition's settings
        "intervals of 0.05 s", "from 0.5 s on", "at h = 10 ms",  # recipe 2's inputs
        "a disc of 10 mm radius, 0.5 mm thick, at 100 Pa",  # the scene's geometry and load
        "at 100 Pa, fields 0–12 and 0–15 MV/m",  # the static map's grid (inputs)
        "matrix 10 MV/m, fiber 15 MV/m (Tuning)", "a = (E / 10 MV/m)²", "its 10 MV/m limit",
        # the controller's limits and scaling (Tuning)
        "with the true pressure at 100 Pa", "steps by 20 Pa", "1 µm on the peak, 2 Pa per sample", "10 µm and 1 Pa)",
        "| 10 µm RMS noise on the peak |", "noise of 10 µm RMS", "rises from 100 to 120 Pa",
        # the filter's noise settings (Tuning) and the conditions' inputs
        "−0.4, +0.2, −0.2 mm", "a 0.1 mm sine at 0.25 Hz", "The reference steps 3 mm up", "allowed to 11 MV/m",
        "at the 11 MV/m limit", "allowed to 12 MV/m", "at a 12 MV/m limit", "(+3 mm above the passive peak",
        # the reference's inputs
        "state, ±0.5 mm", "| +0.5 mm |", "| −0.5 mm |",  # the transition's targets (inputs)
        "gives 1.90 mm at 100 Pa (spiral 45°)", "the peak at 1.90 mm from",  # the recipes' target and scene (inputs)
        "h = 12.5 ms, to 0.2 % of the target",  # the test's step and bound (tests/test_reduced_opti.py)
    ],
    "docs/system.md": [
        "does not converge in 20 iterations",  # the iterated exchange's cap (engine.run_fmpy max_iterations)
        "tube, for 3 s", "steps of 0.5–10 ms", "on a 0.5 ms grid",  # the coupling study's inputs
        "| 0.5 ms | 1 ms | 2 ms | 5 ms | 10 ms |", "from 0.5 to 10 ms", "at 0.5–2 ms", "and 5–10 ms",
        "At 1 L and 1 ms", "at 10 mL (1 ms)", "at 10 mL and 1 ms", "at 1 ms: ecos within", "at 1 ms and 1 L",
        # the study's communication steps
        "at ≤ 10 ms", "at ≤ 2 ms",  # the recommendation's settings
        "100 → 200 Pa at 0.1 s", "opening at 0.1 s and shutting at 1.0 s",  # the protocols
        "p_abs ≈ 101 kPa",  # the atmosphere (an input)
        "a 1.5 mm × 500 mm tube",  # the tube's geometry
        "(on a 100 Pa step)", "(source at 200 Pa)",  # the protocols' inputs
    ],
    "docs/sweep.md": [
        "110 cases: 10", "the example's 110 cases",  # the example spec's grid (an input)
        "the installed command on 48 cases",  # the reproducibility tests' grid (an input)
        "(goal: 30x)",  # issue 21's goal for the compiled path
    ],
    "docs/sweep/README.md": [
        "at 12 MV/m", "R = 10 mm, 0.5 mm thick, 100 Pa, a fiber field of 12 MV/m", "(0–90° from radial)",
        "= 110 cases", "angles 0, 30, 60, 90°", "on the 45° scene",  # the scene's and the grids' inputs
        "the peak's error under 0.3 %",  # the test's bound
    ],
    "docs/fullfield.md": [
        "goal of 0.2 % at", "the goal of 10 minutes",  # issue 32's goals
        "≥ 2.5× faster is met", "≤ 6 Newton iterations per load step",  # issue 25's and issue 3's goals
        "at 3D `fine` (50 cases)",  # the paper report's cases (an input)
        "graded 1.5x toward the pinned rim",  # the mesh's grading
        "growing 10 % to η̄/5", "(it was η̄/100, 5 %, η̄/10)", "growing 5 % to η̄/10", "10 % growth to η̄/4",
        # the time schedules, now and before
        "with η̄ = 1e-2 s", "at η̄ = 1e-4 s", "(η̄ = 0.25 s, 12 η̄ long)",  # the protocols' inputs
        "already passes 63 %", "the instant passes 90 %",  # t63 and t90's definitions
        "The first step is 5 % of the pressure (it was 25 %,",  # the load path's first step
        "in 0.5 % steps",  # the snap-through walk's step
        "0.6 GB per tangent at paper",  # the arrays' size, 45,360 × 8 × 27 × 8 doubles, not measured
        "by less than 0.1 % with every step halved",  # the test's bound
        "within 0.3 % of the axisymmetric Richardson value",  # the test's bound (reference_build.TOLERANCE)
        "≤ 45 s on one core", "Peak memory ≤ 2 GB", "wall ≤ 180 s",  # issue 25's and issue 3's goals
        "(divergence at 5 Pa)",  # the first load step's pressure (5 % of 100 Pa)
        "`circle-isotropic-passive` at 1200 Pa", "deflection at 100 Pa)", "reaches 10 MV/m at every 3D level",
        "at its rim before 10 MV/m",
        # the scenes' loads (inputs)
        "maximum is 939.59 Pa",  # the classical solution's pressure maximum (tests/classical_membrane.py)
    ],
}


# The code's docstrings and comments carry no measured figure at all (history and measurements belong in
# docs/); only what nothing measures: a setting, an input, a tolerance, a closed form, a definition.
CODE_FOLDERS = ("contractile", "fullfield", "reduced", "fmu", "control", "system", "app")
CODE_ALLOWED: dict[str, list[str]] = {
    "contractile/fibers.py": ["circumferential α = 90°"],  # the directions' definition
    "contractile/inputs.py": ["10,000 MV/m: far beyond"],  # FIELD_MAX_V_PER_M, a bound
    "contractile/verification.py": ["differ by < 0.2 %"],  # the check's bound
    "fullfield/axisym.py": ["4x smaller there"],  # RIM_GRADING, the mesh's grading
    "fullfield/isochoric.py": ["a dilatation error of 1 % is"],  # an illustration of κ = 10³ μ, a closed form
    "fullfield/limit.py": ["steps of 0.5 %", "within 10 %, the path", "steps of 0.5 % of its height", "up to 10 % higher"],
    # the snap-through walk's settings (RAISE, the stall's window)
    "fullfield/mesh.py": ["cells along 40 mm, cells along 30 mm"],  # the rectangle's size (an input)
    "fullfield/sdirk2.py": ["within 1.42 times"],  # SDIRK2's second base: a closed form of its γ
    "fullfield/steady.py": ["5 % of the load"],  # FIRST_PRESSURE_STEP
    "fullfield/transient.py": ["grow by 10 % up to"],  # the time schedule
    "reduced/cap.py": ["5.9 % above Hencky's", "/(2h)"],  # two closed forms' ratio; a formula's 2h
    "reduced/ladder.py": ["within 1 % of the full field"],  # the documented tolerance (docs/validation.md)
    "reduced/native.py": ["300 samples (10 ms)"],  # the sampling
    "reduced/steady.py": ["at 1 % of the pressure", "Starts at 1 % of the pressure"],  # the load path's start (a setting)
    "reduced/transient.py": ["grow 5 % per step"],  # the time schedule
    "fmu/build.py": ["meet 1 % on the steady", "peak and 2 % on t90", "within 1 % there"],  # the documented tolerances
    "control/demo.py": ["+0.4, −0.4, +0.2, −0.2 mm at 0.5, 1.5, 2.5, 3.5 s and a 0.1 mm sine", "+20 % of the scene's pressure at 2 s",
                        "from 0.5 s after it"],  # the reference, the disturbance and the scoring window (inputs)
    "control/model.py": ["η̄ = 0.25 s", "h / (2 η̄) = 4 % at h = 20 ms"],  # the scene's η̄ and a closed-form estimate
    "control/nmpc.py": ["E_ref = 10 MV/m", "a 0.01 mm error", "a = (E / 10 MV/m)²"],  # the controller's scaling (settings)
    "control/transition.py": ["a = (E / 10 MV/m)²", "default 1 % of the move"],  # the scaling and the tolerance
    "app/paper.py": ["0.6–1 mm apart", "at 10 MV/m [Pa]", "at 12 MV/m [Pa]"],  # the mesh's spacing, the paper's inputs
    "app/reference_build.py": ["≤ 0.3 % on peak deflection", "passes 63 %"],  # the tolerance, t63's definition
    "app/report.py": ["Co-Simulation at 1 ms"],  # the step's setting
    "app/tradeoff/__init__.py": ["at 1, 10 and 100 ms"],  # the trade's steps (settings)
    "app/tradeoff/summary.py": ["`CS 100 ms`"], "app/tradeoff/table.py": ["CS 10 ms"],  # a resolution's name
    "app/tradeoff/truth.py": ["passes 63 %"],  # t63's definition
    "contractile/quantities.py": ["63.2 %: the viscous", "by more than 5 %"],  # 1 − 1/e; POOR_CONDITION's meaning
}


def prose(source: str) -> list[tuple[int, str]]:
    """A Python file's comments and docstrings (module, class, function): (line, text)."""
    out = [(token.start[0], token.string) for token in tokenize.generate_tokens(io.StringIO(source).readline)
           if token.type == tokenize.COMMENT]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                out.append((first.lineno, first.value.value))
    return sorted(out)


def untagged_in_code(name: str, source: str) -> list[str]:
    """Each measured-looking figure of a file's comments and docstrings not inside an allowed phrase."""
    problems = []
    for line, text in prose(source):
        allowed = [m.span() for phrase in CODE_ALLOWED.get(name, [])
                   for m in re.finditer(r"\s+".join(re.escape(word) for word in phrase.split()), text)]
        for match in MEASURE.finditer(text):
            if not any(a <= match.start() and match.end() <= b for a, b in allowed):
                problems.append(f"{name}:{line + text.count(chr(10), 0, match.start())}: {match.group(0)!r}")
    return problems


def code_files() -> list[str]:
    return [str(p.relative_to(ROOT)) for folder in CODE_FOLDERS for p in sorted((ROOT / folder).rglob("*.py"))]


def _without_tags_code_and_generated(text: str) -> str:
    """The text a reader sees typed by hand: fig tags, code and generated sections blanked (same length)."""
    blank = lambda m: re.sub(r"[^\n]", " ", m.group(0))  # noqa: E731 (keeps line numbers and offsets)
    text = FIGURE.sub(blank, text)
    for begin, end in GENERATED:
        text = re.sub(re.escape(begin) + r".*?" + re.escape(end), blank, text, flags=re.S)
    text = re.sub(r"```.*?```", blank, text, flags=re.S)
    return re.sub(r"`[^`\n]*`", blank, text)


def untagged(document: str, text: str) -> list[str]:
    """Each untagged measured-looking figure not inside an allowed phrase: `document:line: figure`."""
    seen = _without_tags_code_and_generated(text)
    allowed = []
    for phrase in ALLOWED.get(document, []):
        pattern = r"\s+".join(re.escape(word) for word in phrase.split())
        allowed += [m.span() for m in re.finditer(pattern, text)]
    problems = []
    for match in MEASURE.finditer(seen):
        if not any(a <= match.start() and match.end() <= b for a, b in allowed):
            problems.append(f"{document}:{seen.count(chr(10), 0, match.start()) + 1}: {match.group(0)!r}")
    return problems


def test_no_measured_figure_is_typed_by_hand():
    problems = [p for doc in DOCUMENTS for p in untagged(doc, (ROOT / doc).read_text())]
    assert problems == [], "\n".join(problems)


def test_the_scan_catches_a_typed_figure_and_spares_tags_and_allowed_phrases():
    text = ("steady 0.15–0.6 s and 4.0 GB, 37x faster, +1.4 % high; "
            "<!--fig docs/tradeoff/summary.json baseline_MB/max .0f-->89<!--/fig--> MB; `1 ms` in code; "
            "the first communication point past 90 %; a peak of 2.36 mm, a stress of −280 Pa; "
            "5 mm² and 2 Pa/s are other units; CS 100 ms")
    found = untagged("docs/tradeoff/README.md", text)
    assert [f.split(": ", 1)[1] for f in found] == ["'0.15–0.6 s'", "'4.0 GB'", "'37x'", "'+1.4 %'", "'2.36 mm'",
                                                    "'−280 Pa'"]


def test_no_measured_figure_is_in_the_codes_docstrings_or_comments():
    problems = [p for name in code_files() for p in untagged_in_code(name, (ROOT / name).read_text())]
    assert problems == [], "\n".join(problems)


def test_the_scan_catches_a_speed_up_a_ratio_and_a_count_in_a_document_and_in_a_docstring():
    text = "The loop is 3.2× faster, 35 times the rate, in 264 steps; a 24 × 24 block and 12 × 10 × 2 cells are sizes."
    assert [f.split(": ", 1)[1] for f in untagged("docs/fullfield.md", text)] == ["'3.2×'", "'35 times'", "'264 steps'"]
    source = f'''"""A module.\n\n{text}"""\n\n\ndef f():\n    """400 k instructions, 4–6 Newton iterations."""\n    return 1  # 2.5 × slower\n'''
    assert [f.split(": ", 1)[1] for f in untagged_in_code("reduced/example.py", source)] == [
        "'3.2×'", "'35 times'", "'264 steps'", "'400 k instructions'", "'4–6 Newton iterations'", "'2.5 ×'"]


def test_every_allowed_phrase_is_still_in_its_document():
    """An allow-list entry whose text is gone is dead: remove it."""
    for doc, phrases in ALLOWED.items():
        text = (ROOT / doc).read_text()
        for phrase in phrases:
            assert re.search(r"\s+".join(re.escape(w) for w in phrase.split()), text), f"{doc}: {phrase!r}"


def test_every_allowed_phrase_is_still_in_its_code_file():
    for name, phrases in CODE_ALLOWED.items():
        text = "\n".join(t for _, t in prose((ROOT / name).read_text()))
        for phrase in phrases:
            assert re.search(r"\s+".join(re.escape(w) for w in phrase.split()), text), f"{name}: {phrase!r}"
