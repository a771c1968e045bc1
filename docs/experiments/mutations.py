#!/usr/bin/env python3
"""The mistakes of the outside-checks issue, made by hand: each replaces one exact piece of the
source, runs the tests that should catch it, prints which failed, and restores the file.
Run from the repository root: python3 docs/experiments/mutations.py [NAME ...]
"""
import subprocess, sys, re
muts = {
 'a_events_one_step_late': ('crates/stl-plan/src/simulate.rs',
   "let first = triggered_at.unwrap_or(due.max(earliest));",
   "let first = triggered_at.unwrap_or(due.max(earliest)) + 1;",
   ['cargo','test','-p','stl-plan','--test','simulate','--test','counted']),
 'b_vx_sign': ('crates/stl-plan/src/signal.rs',
   "let (vx, vy) = ((next[0] - prev[0]) / span, (next[1] - prev[1]) / span);",
   "let (vx, vy) = ((prev[0] - next[0]) / span, (next[1] - prev[1]) / span);",
   ['cargo','test','-p','stl-plan','--test','counted','--test','planner']),
 'c_score_drops_out': ('crates/stl-plan/src/execute.rs',
   "    let monitor = Monitor::new(&pnf(formula), maze, options.clone())?;\n    let signal = trajectory_signal_on(maze, &executed, needs_clearance(formula))?;",
   "    let dropped = pnf(formula).map_atoms(&mut |a| match a { stl_core::Atom::Region(r) if !r.inside => stl_core::Atom::Linear(stl_core::LinearPredicate { terms: vec![stl_core::Term { coeff: 1.0, var: \"x\".into() }], cmp: stl_core::Cmp::Gt, rhs: -1e300 }), other => other.clone() });\n    let monitor = Monitor::new(&dropped, maze, options.clone())?;\n    let signal = trajectory_signal_on(maze, &executed, needs_clearance(formula))?;",
   ['cargo','test','-p','stl-plan','--test','counted']),
 'd_blocked_misses_event_step': ('crates/stl-plan/src/simulate.rs',
   "initial.is_free_point(executed[t]) && !timeline.at(t).is_free_point(executed[t])",
   "initial.is_free_point(executed[t]) && !timeline.at(t.saturating_sub(1)).is_free_point(executed[t])",
   ['cargo','test','-p','stl-plan','--test','simulate','--test','counted']),
 'e_plan_exits_0': ('crates/stl-zero-cli/src/cli/plan.rs',
   "    Ok(if exec.success {\n        Exit::Met\n    } else {\n        Exit::NotMet\n    })\n}\n\n/// The plan and its execution in map coordinates",
   "    Ok(Exit::Met)\n}\n\n/// The plan and its execution in map coordinates",
   ['cargo','test','-p','stl-zero-cli','--test','cli_ros_map','--test','cli_plan']),
 'f_stop_creeps_a_cell': ('crates/stl-plan/src/simulate.rs',
   "                self.reference.push(here);\n                self.stop = Some((k, reason.clone()));",
   "                let prev = self.executed[k.saturating_sub(1)];\n                let d = [here[0] - prev[0], here[1] - prev[1]];\n                let n = d[0].hypot(d[1]).max(1e-9);\n                let s = self.timeline.now().cell_size();\n                self.reference.push([here[0] + s * d[0] / n, here[1] + s * d[1] / n]);\n                self.stop = Some((k, reason.clone()));",
   ['cargo','test','-p','stl-plan','--test','simulate','--test','counted']),
 'g_within_always_true': ('crates/stl-plan/src/simulate.rs',
   "        let within_stopping_distance = {",
   "        #[allow(clippy::overly_complex_bool_expr)]\n        let within_stopping_distance = true || {",
   ['cargo','test','-p','stl-plan','--test','simulate','--test','counted']),
 'h_sliding_min_long_window': ('crates/stl-core/src/window.rs',
   "pub fn sliding_min_into(r: &[f64], a: usize, b: usize, out: &mut Vec<f64>) {\n",
   "pub fn sliding_min_into(r: &[f64], a: usize, b: usize, out: &mut Vec<f64>) {\n    if b >= r.len() && !r.is_empty() {\n        out.clear();\n        out.push(r.iter().copied().fold(f64::INFINITY, f64::min));\n        return;\n    }\n",
   ['cargo','test','-p','stl-core','--test','window_scale','--test','properties','--features','proptest']),
}
names = sys.argv[1:] or list(muts)
for name in names:
    path, old, new, cmd = muts[name]
    src = open(path).read()
    assert src.count(old) == 1, (name, src.count(old))
    open(path,'w').write(src.replace(old, new))
    try:
        r = subprocess.run(cmd + ['--no-fail-fast'], capture_output=True, text=True, timeout=1500)
        out = r.stdout + r.stderr
        failed = re.findall(r'^test (\S+) \.\.\. FAILED', out, re.M)
        compile_err = 'error[' in out or 'could not compile' in out
        print(f"{name}: rc={r.returncode} compile_error={compile_err} failed={failed}", flush=True)
        if compile_err:
            print(out[-3000:])
    finally:
        open(path,'w').write(src)
