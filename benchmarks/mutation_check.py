"""Mutation check: do the tests catch deliberate one-line bugs? (issue 19; not part of CI)

Each mutant replaces one exact snippet, found exactly once in the whole package (the module
is found by its content, so splitting a module does not break a mutant).
Mutants are applied one at a time to a temporary copy of the repository (the working tree
itself is never modified), and the relevant test files run against that copy
(``pytest -x``); a mutant is *caught* when they fail, and *survives* when they pass. The
unmutated copy must pass the same tests first. Prints one row per mutant and the score.

Run (a few minutes on 2 cores; one pytest process at a time)::

    PYTHONPATH=$PWD python benchmarks/mutation_check.py            # all mutants
    PYTHONPATH=$PWD python benchmarks/mutation_check.py --list     # names only
    PYTHONPATH=$PWD python benchmarks/mutation_check.py --only coulomb_pendulum_uses_spar_rate

Exit status: 0 when every mutant is caught, 1 when one survives (2: bad mutant definition).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = "spherobot_drake"
#: Copied into the temporary tree (the tests read some of these files).
COPIED = ("spherobot_drake", "tests", "benchmarks", "diagrams", "pyproject.toml", "README.md")
TIMEOUT_S = 600


@dataclasses.dataclass(frozen=True)
class Mutant:
    """One deliberate bug: ``old`` (exactly once in the package, or in ``module`` if given)
    becomes ``new``."""

    name: str
    old: str
    new: str
    tests: tuple[str, ...]   # test files (relative to tests/) that should catch it
    from_issue: bool = False  # one of issue 19's planted bugs
    why: str = ""
    module: str = ""  # where to look (relative to spherobot_drake/); "": the whole package


def caught_by(tests: tuple[str, ...], *rows: tuple[str, str, str, str],
              from_issue: bool = False, module: str = "") -> tuple[Mutant, ...]:
    """Mutants that the test files ``tests`` should catch, one per ``(name, old, new, why)``."""
    return tuple(Mutant(name, old, new, tests, from_issue, why, module)
                 for name, old, new, why in rows)


def planted(tests: tuple[str, ...], *rows: tuple[str, str, str, str]) -> tuple[Mutant, ...]:
    """:func:`caught_by` for issue 19's planted bugs."""
    return caught_by(tests, *rows, from_issue=True)


def package_files() -> list[pathlib.Path]:
    return sorted((ROOT / PACKAGE).rglob("*.py"))


def locate(mutant: Mutant, files: list[pathlib.Path] | None = None) -> list[pathlib.Path]:
    """The package modules (or ``mutant.module``) holding ``mutant.old``, once per occurrence
    (one entry when the mutant is well defined); found by content, so a module split does not
    break a mutant."""
    found = []
    for path in files if files is not None else package_files():
        if not mutant.module or path == ROOT / PACKAGE / mutant.module:
            found += [path] * path.read_text().count(mutant.old)
    return found


PHYSICS_TESTS = ("test_friction_and_pfl_reference.py",)
REDUCTION_TESTS = ("test_actuator_controllers.py", *PHYSICS_TESTS)
MAPPER_TESTS = ("test_angle_mapper.py", "test_mapper_branches.py")
TASK_TESTS = ("test_task_space.py", "test_branches.py")

MUTANTS: tuple[Mutant, ...] = (
    # --- issue 19's planted bugs -------------------------------------------------------------
    *planted(PHYSICS_TESTS,
        ("coulomb_pendulum_uses_spar_rate", "coulomb_P * ops.tanh(rate_P / eps)",
         "coulomb_P * ops.tanh(rate_D / eps)",
         "pendulum Coulomb term evaluated at the spar's rate"),
    ),
    *planted(REDUCTION_TESTS,
        ("reduction_S_DP_scaled", "s_DP = M[3][4] - (m03 * k0P + m13 * k1P + m23 * k2P)",
         "s_DP = M[3][4] - 0.99 * (m03 * k0P + m13 * k1P + m23 * k2P)",
         "a 0.99 factor in a term of actuator_reduction (shared by plant and PFL)"),
        ("reduction_h_scaled", "h = (m03 * g[0] + m13 * g[1] + m23 * g[2] - f[3],",
         "h = (0.99 * (m03 * g[0] + m13 * g[1] + m23 * g[2]) - f[3],",
         "a 0.99 factor in the bias h of actuator_reduction"),
    ),
    *planted(("test_branches.py",),
        ("gimbal_guard_anti_windup_inverted",
         "held_by_guard = guard is not None and value_of(guard @ error) < 0.0",
         "held_by_guard = guard is not None and value_of(guard @ error) > 0.0",
         "the gimbal guard's anti-windup holds the wrong way"),
        ("gimbal_guard_anti_windup_removed",
         "held_by_guard = guard is not None and value_of(guard @ error) < 0.0",
         "held_by_guard = False", "the gimbal guard's anti-windup disabled"),
    ),
    # --- physics core ------------------------------------------------------------------------
    *caught_by(PHYSICS_TESTS,
        ("viscous_pendulum_uses_spar_coefficient", "viscous_D * rate_D, viscous_P * rate_P",
         "viscous_D * rate_D, viscous_D * rate_P", "pendulum viscous friction with the spar's b"),
        ("coulomb_smoothing_doubled", "coulomb_D * ops.tanh(rate_D / eps)",
         "coulomb_D * ops.tanh(rate_D / (2.0 * eps))", "spar Coulomb with 2ε"),
        ("coulomb_spar_uses_pendulum_coefficient", "friction_D = friction_D + coulomb_D",
         "friction_D = friction_D + coulomb_P", "spar Coulomb with the pendulum's c"),
    ),
    *caught_by(("test_multibody_energy.py",),
        ("gravity_on_pendulum_halved", "mP * (bias_v[2] + model.gravity)",
         "mP * (bias_v[2] + 0.5 * model.gravity)", "gravity load on the pendulum"),
        # (Dropping m_DP's m_P term is an equivalent mutant: (a1 × ρ)·(a2 × ρ) = 0, a2 ⟂ ρ.)
        ("mass_matrix_PP_wrong_moment", "m_PP = IP[1] + mP * _dot(a2_rho, a2_rho)",
         "m_PP = IP[0] + mP * _dot(a2_rho, a2_rho)", "pendulum's moment about its joint axis"),
    ),
    *caught_by(PHYSICS_TESTS,
        ("reduction_K_row_swapped", "(C * m03 + E * m13 + F * m23, C * m04 + E * m14 + F * m24))",
         "(C * m03 + E * m13 + F * m23, C * m04 + E * m14 + E * m24))",
         "one cofactor wrong in K = M11⁻¹ M12"),
        ("forward_dynamics_S_inverse_transposed_term",
         "acc_P = S_inverse[1][0] * e_D + S_inverse[1][1] * e_P",
         "acc_P = S_inverse[1][0] * e_D + S_inverse[0][0] * e_P",
         "α̈_P from the wrong entry of S⁻¹"),
        ("pfl_torque_wrong_entry", "S[1][0] * u_D + S[1][1] * u_P + h[1]",
         "S[1][0] * u_D + S[0][0] * u_P + h[1]", "PFL τ_P from the wrong entry of S"),
    ),
    *caught_by(("test_multibody_energy.py",),
        ("quaternion_rate_sign", "0.5 * (w * wx + (wy * qz - wz * qy))",
         "0.5 * (w * wx + (wz * qy - wy * qz))", "q̇ cross-product sign"),
        ("potential_energy_pendulum_sign", "+ model.pendulum_mass * kin.pendulum_com[2])",
         "- model.pendulum_mass * kin.pendulum_com[2])", "pendulum height in U"),
    ),
    # --- control blocks ----------------------------------------------------------------------
    *caught_by(TASK_TESTS,
        ("saturation_anti_windup_inverted",
         "if value_of(accel[0] * error[0] + accel[1] * error[1]) <= 0.0:",
         "if value_of(accel[0] * error[0] + accel[1] * error[1]) >= 0.0:",
         "tilt-limit anti-windup holds the wrong way"),
        ("saturation_anti_windup_always",
         "if value_of(accel[0] * error[0] + accel[1] * error[1]) <= 0.0:",
         "if False:", "integrator held whenever saturated (no unwinding)"),
        ("saturation_anti_windup_no_fade",
         "return (1.0 + band - magnitude / max_acceleration) / band",
         "return 0.0", "the hold switches at the tilt limit instead of fading in"),
    ),
    # (The plant clips the same way, plant._motor_torque: these two mutate stage 2's clip.)
    *caught_by(("test_actuator_controllers.py", "test_branches.py"),
        ("torque_clip_pendulum_uses_spar_limit", "min(max(tau_P, -limit_P), limit_P)",
         "min(max(tau_P, -limit_D), limit_D)", "τ_P clipped to the spar's limit"),
        ("torque_clip_one_sided", "min(max(tau_D, -limit_D), limit_D)", "min(tau_D, limit_D)",
         "no lower clip on τ_D"), module="control/actuator_loop.py",
    ),
    *caught_by(("test_actuator_controllers.py",),
        ("pd_command_rate_sign", "kd * (rate_P - alpha_P_dot)", "kd * (rate_P + alpha_P_dot)",
         "damping term sign"),
    ),
    *caught_by(("test_branches.py", "test_angle_mapper.py"),
        ("nearest_branch_off_by_half_turn",
         "turns = math.floor((value_of(angle) - value_of(reference) + math.pi) / TWO_PI)",
         "turns = math.floor((value_of(angle) - value_of(reference)) / TWO_PI)",
         "unwrapping without the +π"),
        ("nearest_branch_one_turn_off", "+ math.pi) / TWO_PI)\n    return angle - TWO_PI * turns",
         "+ math.pi) / TWO_PI)\n    return angle - TWO_PI * (turns + 1)",
         "unwrapping one turn off"),
    ),
    *caught_by(MAPPER_TESTS,
        ("mapper_rate_P_sign", "rate_P = d0 * rho - n0 * rho_dot",
         "rate_P = d0 * rho + n0 * rho_dot", "α̇P,d sign of the ρ̇ term"),
    ),
    *planted(("test_mapper_branches.py",),
        ("mapper_near_lock_rate_discontinuous", "rate_D = cross / (rho * guard)",
         "rate_D = cross / (rho * rho + guard * guard)",
         "near-lock α̇D,d no longer continuous at ρ = guard"),
    ),
    *caught_by(MAPPER_TESTS,
        ("mapper_near_lock_rate_formula", "rate_D = cross / (rho * guard)",
         "rate_D = cross / (guard * guard)",
         "near-lock α̇D,d continuous but not the documented formula"),
        ("mapper_near_lock_branch_dropped", "if rho_value >= guard:", "if rho_value > 0.0:",
         "no floor: α̇D,d unbounded near the lock"),
        ("pointing_damping_taper_linear", "taper = 1.0 - ratio * ratio", "taper = 1.0 - ratio",
         "DLS damping discontinuous at cos αP = −σ0"),
        ("pointing_damping_region_halved", "if sigma < sigma0:", "if sigma < 0.5 * sigma0:",
         "damping switched on late"),
        ("pointing_damping_squared_missing",
         "damping_squared = damping * damping * taper * taper",
         "damping_squared = damping * taper * taper", "λ0 instead of λ0²"),
        ("pointing_clik_error_sign",
         "v0, v1, v2 = d0 + k * (n0 - m0), d1 + k * (n1 - m1), d2 + k * (n2 - m2)",
         "v0, v1, v2 = d0 + k * (m0 - n0), d1 + k * (m1 - n1), d2 + k * (m2 - n2)",
         "CLIK drives the pointing error up"),
        ("pointing_rate_clip_missing_P",
         "rate_D, rate_P = _clip(rate_D, limit), _clip(rate_P, limit)",
         "rate_D, rate_P = _clip(rate_D, limit), rate_P", "α̇P,ref not clipped"),
        ("pointing_acceleration_limit_ignored",
         "kv, a_limit = config.rate_gain, config.acceleration_limit",
         "kv, a_limit = config.rate_gain, 10.0 * config.acceleration_limit",
         "α̈_d clipped at 10× its limit"),
        ("pointing_clip_lower_side", "return 0.0 * x - limit", "return 0.0 * x + limit",
         "clip maps −∞ to +limit"),
        ("mapper_initial_rate_not_clipped",
         "rates = [min(max(rate, -limit), limit) for rate in x[StateIndex.ALPHA_DOT]]",
         "rates = list(x[StateIndex.ALPHA_DOT])", "α̇_d starts outside the rate box"),
        ("mapper_locked_drops_present_alpha_D", "alpha_D = alpha_now[0] + 0.0 * n1",
         "alpha_D = 0.0 * n1", "at the lock αD,d = 0 instead of the present αD"),
    ),
    *caught_by(("test_branches.py",),
        ("gimbal_guard_wrong_side", "(1.0 if _v(s) >= 0.0 else -1.0)",
         "(-1.0 if _v(s) >= 0.0 else 1.0)", "guard pushes toward the lock"),
        ("gimbal_guard_band_shifted", "depth = eta - (eta_max - width)",
         "depth = eta - (eta_max - 0.5 * width)", "guard band starts late"),
        ("gimbal_guard_barrier_floor_ignored",
         "psi = depth / (gap if _v(gap) > _BARRIER_FLOOR else _BARRIER_FLOOR)",
         "psi = depth / max(_v(gap), 1e-9)", "guard unbounded at the limit"),
    ),
    *caught_by(TASK_TESTS,
        ("setpoint_speed_limit_inverted", "if speed > max_speed:", "if speed < max_speed:",
         "setpoint cruise limit applied when near"),
        ("trajectory_feedforward_dropped", "np.array([ax + kd * (vx - u) + kp * (px - x),",
         "np.array([kd * (vx - u) + kp * (px - x),", "eq. 19 without a_ref,x"),
    ),
    *caught_by(("test_tilt.py", "test_task_space.py"),
        ("tilt_saturation_ignores_max_tilt", "if value_of(beta1) > max_tilt:",
         "if value_of(beta1) > 2.0 * max_tilt:", "tilt limit doubled"),
    ),
    *caught_by(("test_actuator_controllers.py",),
        ("servo_kd_uses_kp", "return inertia * kp, inertia * kd",
         "return inertia * kp, inertia * kp", "servo damping gain"),
    ),
)


def _copy_tree(destination: pathlib.Path) -> None:
    for name in COPIED:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, destination / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        elif source.exists():
            shutil.copy2(source, destination / name)


def _run_tests(tree: pathlib.Path, tests: tuple[str, ...]) -> tuple[bool, float, str]:
    """``(passed, seconds, last line)`` of pytest on ``tests`` in ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
               *[f"tests/{t}" for t in tests]]
    start = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True,
                              timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return False, time.perf_counter() - start, f"timeout after {TIMEOUT_S} s"
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    return done.returncode == 0, time.perf_counter() - start, (lines[-1] if lines else "")


def _check_definitions(mutants) -> list[str]:
    problems = []
    names = [m.name for m in mutants]
    if len(set(names)) != len(names):
        problems.append("duplicate mutant names")
    files = package_files()
    for mutant in mutants:
        places = locate(mutant, files)
        if len(places) != 1:
            where = mutant.module or "the package"
            problems.append(f"{mutant.name}: snippet found {len(places)} times in {where}")
            continue
        path = places[0]
        text = path.read_text()
        try:
            compile(text.replace(mutant.old, mutant.new), str(path), "exec")
        except SyntaxError as error:
            problems.append(f"{mutant.name}: mutated file does not compile: {error}")
        for test in mutant.tests:
            if not (ROOT / "tests" / test).exists():
                problems.append(f"{mutant.name}: no test file tests/{test}")
    return problems


def run(mutants) -> list[tuple[Mutant, bool, float, str]]:
    """Apply each mutant to a fresh copy, run its tests; return (mutant, caught, s, line)."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="mutation_") as tmp:
        tree = pathlib.Path(tmp) / "repo"
        tree.mkdir()
        _copy_tree(tree)
        baseline_tests = tuple(sorted({t for m in mutants for t in m.tests}))
        passed, seconds, line = _run_tests(tree, baseline_tests)
        print(f"baseline (no mutant): {'pass' if passed else 'FAIL'} in {seconds:.0f} s "
              f"({line})", flush=True)
        if not passed:
            raise SystemExit("the unmutated tests fail: fix them before checking mutants")
        for mutant in mutants:
            target = tree / locate(mutant)[0].relative_to(ROOT)
            original = target.read_text()
            target.write_text(original.replace(mutant.old, mutant.new))
            try:
                passed, seconds, line = _run_tests(tree, mutant.tests)
            finally:
                target.write_text(original)
            caught = not passed
            rows.append((mutant, caught, seconds, line))
            print(f"{'caught  ' if caught else 'SURVIVED'} {mutant.name:45s} {seconds:5.0f} s  "
                  f"{'[issue] ' if mutant.from_issue else ''}{line}", flush=True)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--list", action="store_true", help="print the mutants and exit")
    parser.add_argument("--only", nargs="*", help="names of the mutants to run")
    args = parser.parse_args(argv)
    mutants = MUTANTS if not args.only else tuple(m for m in MUTANTS if m.name in args.only)
    if args.only and len(mutants) != len(args.only):
        print(f"unknown mutant in {args.only}", file=sys.stderr)
        return 2
    problems = _check_definitions(mutants)
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 2
    if args.list:
        for m in mutants:
            path = locate(m)[0].relative_to(ROOT / PACKAGE).as_posix()
            print(f"{m.name:45s} {path:26s} {'[issue] ' if m.from_issue else ''}{m.why}")
        return 0
    rows = run(mutants)
    issue = [caught for m, caught, _, _ in rows if m.from_issue]
    own = [caught for m, caught, _, _ in rows if not m.from_issue]
    survivors = [m.name for m, caught, _, _ in rows if not caught]
    print(f"\nissue 19's mutants caught: {sum(issue)}/{len(issue)}; the others: "
          f"{sum(own)}/{len(own)} ({100.0 * sum(own) / max(len(own), 1):.0f} %); "
          f"total {sum(issue) + sum(own)}/{len(rows)}")
    print("survivors: " + (", ".join(survivors) if survivors else "none"))
    return 0 if not survivors else 1


if __name__ == "__main__":
    sys.exit(main())
