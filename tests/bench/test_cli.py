"""Bad input: one line naming the valid values, exit code 2, no traceback, no partial file."""

import json
import subprocess
import sys

import pytest

from bench.__main__ import main


def run(argv, capsys):
  with pytest.raises(SystemExit) as exit_info:
    sys.exit(main(argv))
  err = capsys.readouterr().err.strip()
  return exit_info.value.code, err


BAD = [
    (["train", "--algo", "nope"], "valid algorithms: a2c, mtac, distral-1col, distral-2col"),
    (["train", "--algo", "mtac@lr=2"], "field one of mtac's settings n_step, gamma, init_log_std, entropy_coef"),
    (["train", "--algo", "a2c@alpha=0"], "field one of a2c's settings n_step"),
    (["train", "--algo", "distral-1col@alpha=0"], "kl_coef, ent_coef; got 'alpha=0'"),
    (["train", "--algo", "mtac@alpha=2"], "alpha must be in [0, 1]"),
    (["train", "--algo", "mtac,mtac"], "algorithm(s) mtac listed more than once"),
    (["train", "--tasks", "reacher-2,reacher-2"], "task(s) reacher-2 listed more than once"),
    (["speed", "--backend", "mjx,mjx"], "backend(s) mjx listed more than once"),
    (["run", "--alpha-sweep", "0,2", "--no-speed"], "comma list of numbers in [0, 1]"),
    (["run", "--alpha-sweep", "0,2"], "comma list of numbers in [0, 1]"),   # before any speed point
    (["run", "--algo", "nope"], "valid algorithms"),
    (["train", "--tasks", "reacher-7"], "valid link counts are 2 to 4"),
    (["train", "--tasks", "pusher-2"], "valid tasks: reacher-2"),
    (["train", "--backend", "physx"], "valid backends: mujoco, mjx"),
    (["train", "--seeds", "0"], "must be a positive integer"),
    (["train", "--episodes", "-3"], "must be a positive integer"),
    (["train", "--num-envs", "0"], "must be a positive integer"),
    (["train", "--tasks", "reacher-2,insert-2", "--algo", "a2c", "--share-world"], "no world is shared"),
    (["run", "--backend", "physx"], "valid backends"),
    (["run", "--seeds", "0", "--no-speed"], "must be a positive integer"),
    (["speed", "--batch", "0"], "positive integers"),
    (["speed", "--batch", "64,1,64"], "batch size(s) 64 listed more than once"),
    (["speed", "--backend", "nope"], "valid: mujoco, mjx"),
    (["parity", "--tasks", "grasp-1"], "valid"),
    (["speed", "--steps", "0"], "must be a positive integer"),
    (["speed", "--train", "--updates", "0"], "must be a positive integer"),
    (["speed", "--seeds", "2", "--together"], "--seeds, --together apply only with --train; leave them out"),
    (["speed", "--train", "--tasks", "reacher-2"], "--tasks applies without --train; leave it out"),
    (["speed", "--train", "--protocol", "parallel", "--fuse-tasks", "on"], "choose from off, world"),
    (["train", "--tasks", ","], "names no task; valid tasks: reacher-2"),
    (["train", "--devices", "2", "--seeds", "3"], "--devices 2: this host has 1 cpu device(s); choose 1 to 1, "
                                                  "or start python with XLA_FLAGS=--xla_force_host_platform_device_count=2"),
    (["run", "--devices", "2"], "--devices 2: this host has 1 cpu device(s)"),   # before any speed point
    (["train", "--seed", "99999999999999999999"], "--seed: must be an integer in [0, 2**32)"),
    (["train", "--seed", "-1"], "--seed: must be an integer in [0, 2**32)"),
    (["parity", "--steps", "0"], "must be a positive integer"),
    (["run", "--devices", "0", "--no-speed"], "must be a positive integer"),
    (["render", "--task", "reacher-2", "--steps", "0"], "must be a positive integer"),
    (["render", "--task", "reacher-2", "--size", "-5"], "must be a positive integer"),
    (["render", "--task", "reacher-2", "--size", "641"], "offscreen framebuffer (640 pixels"),
    (["leaderboard"], "holds no results (no runs/ or speed/ folder)"),
    (["plot"], "holds no results (no runs/ or speed/ folder)"),
]


@pytest.mark.parametrize("argv,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_arguments_get_one_line_and_exit_2(argv, message, capsys, tmp_path):
  code, err = run(argv + ["--out" if argv[0] in ("train", "speed", "parity", "render") else "--results", str(tmp_path)], capsys)
  assert code == 2
  assert len(err.splitlines()) == 1 and err.startswith("error:") and message in err, err
  assert "Traceback" not in err
  assert not any(tmp_path.iterdir())            # nothing written


@pytest.mark.parametrize("config,message", [
    ({"learnin_rate": 0.1}, "unknown config key(s) ['learnin_rate']; valid keys: episodes"),
    ({"seeds": "many"}, "config key 'seeds' must be int, got str"),
    ({"hidden": [40, "x"]}, "'hidden' must be a list of ints"),
    ({"alpha": 2.0}, "alpha must be in [0, 1]"),
    ({"kl_coef": 0.1}, "kl_coef, given for the job, is read by distral-1col, distral-2col only, and "
                       "--algo mtac trains none of them"),
    ({"clip": 0.1}, "unknown config key(s) ['clip']; valid keys: episodes"),
    ([{"chunk": 50}], "holds a JSON list; it must hold one object of Config fields"),
    ("chunk", "holds a JSON str; it must hold one object of Config fields"),
])
def test_bad_config_files(config, message, capsys, tmp_path):
  path = tmp_path / "config.json"
  path.write_text(json.dumps(config))
  out = tmp_path / "runs"
  code, err = run(["train", "--config", str(path), "--out", str(out)], capsys)
  assert code == 2 and len(err.splitlines()) == 1 and message in err, err
  assert not out.exists()


def test_an_algorithms_own_hyperparameter_given_job_wide_names_its_variant(tmp_path):
  """--alpha (or a --config key of one algorithm's own Config) becomes that algorithm's
  override, so the run is named as the sweep's points are; at its default it changes nothing."""
  from bench.cli import train
  from bench.__main__ import build_parser
  path = tmp_path / "config.json"
  path.write_text(json.dumps({"kl_coef": 0.02, "seeds": 2}))
  args = build_parser().parse_args(["train", "--algo", "mtac,a2c,distral-1col,mtac@alpha=0",
                                    "--alpha", "0.25", "--config", str(path)])
  job = train.job_from_args(args)
  assert job.algos == ("mtac@alpha=0.25", "a2c", "distral-1col@kl_coef=0.02", "mtac@alpha=0")
  assert job.config.seeds == 2
  default = build_parser().parse_args(["train", "--algo", "mtac", "--alpha", "0.5"])
  assert train.job_from_args(default).algos == ("mtac",)


@pytest.mark.parametrize("algo,extra,names", [
    ("mtac@alpha=0.0,a2c", [], ("mtac@alpha=0", "a2c")),            # one experiment, one name
    ("mtac@alpha=0.5", [], ("mtac",)),                              # the default is no variant
    ("mtac@alpha=0.25@n_step=5", [], ("mtac@n_step=5@alpha=0.25",)),   # the settings' order
    ("mtac", ["--alpha", "0.1234567"], ("mtac@alpha=0.1234567",)),  # the value given, exactly
    ("mtac@n_step=10", ["--config", "n_step5.json"], ("mtac@n_step=10",)),   # the job's is 5: kept
    ("mtac@n_step=5", ["--config", "n_step5.json"], ("mtac",)),              # the job's value already
])
def test_each_experiment_has_one_algorithm_name(algo, extra, names, tmp_path, monkeypatch):
  from bench.cli import train
  from bench.__main__ import build_parser
  monkeypatch.chdir(tmp_path)
  (tmp_path / "n_step5.json").write_text(json.dumps({"n_step": 5}))
  assert train.job_from_args(build_parser().parse_args(["train", "--algo", algo, *extra])).algos == names


@pytest.mark.parametrize("argv,episodes", [
    (["--family", "insert"], 5000), (["--family", "reacher"], 3000), (["--tasks", "grasp-3"], 5000),
    (["--tasks", "reacher-2,insert-2"], 5000),               # the largest where families mix
    (["--family", "insert", "--episodes", "40"], 40), (["--family", "grasp", "--config", "e.json"], 7),
])
def test_episodes_default_to_the_tasks_study_budget(argv, episodes, tmp_path, monkeypatch):
  from bench.cli import train
  from bench.__main__ import build_parser
  monkeypatch.chdir(tmp_path)
  (tmp_path / "e.json").write_text(json.dumps({"episodes": 7}))
  assert train.job_from_args(build_parser().parse_args(["train", "--algo", "a2c", *argv])).config.episodes == episodes


def test_speed_batch_defaults_per_mode():
  """--batch counts worlds, or with --train episodes per task per update: the physics matrix's
  sizes would ask the trainer for 131072 episodes per task per update."""
  from bench.cli import speed as speed_cli
  from bench.measure import speed
  from bench.__main__ import build_parser
  fill = lambda argv: speed_cli._fill_defaults(build_parser().parse_args(["speed", *argv])).batch
  assert fill([]) == speed.DEFAULT_BATCHES
  assert fill(["--train"]) == "1"
  assert fill(["--train", "--batch", "4"]) == "4"


def test_one_experiment_named_twice_is_refused_with_the_names_it_became(capsys, tmp_path):
  code, err = run(["train", "--algo", "mtac,mtac@alpha=0.25", "--alpha", "0.25", "--out", str(tmp_path)], capsys)
  assert code == 2 and "names one experiment twice: it is mtac@alpha=0.25, mtac@alpha=0.25" in err, err
  code, err = run(["train", "--algo", "mtac,mtac@alpha=0.5", "--out", str(tmp_path)], capsys)
  assert code == 2 and "it is mtac, mtac once defaults" in err, err


def test_real_process_exit_code_and_no_traceback(tmp_path):
  proc = subprocess.run([sys.executable, "-m", "bench", "train", "--algo", "nope", "--out", str(tmp_path)],
                        capture_output=True, text=True)
  assert proc.returncode == 2
  assert proc.stderr.strip().splitlines()[-1].startswith("error: unknown algorithm")
  assert "Traceback" not in proc.stderr


def test_envs_command_lists_nine_tasks_and_one_padded_size_per_family(capsys):
  assert main(["envs"]) == 0
  out = capsys.readouterr().out
  rows = [l.split() for l in out.splitlines() if l.split() and l.split()[0].count("-") == 1 and l.split()[0][-1].isdigit()]
  assert [r[0] for r in rows] == [f"{f}-{n}" for f in ("reacher", "insert", "grasp") for n in (2, 3, 4)]
  for family in ("reacher", "insert", "grasp"):
    fam = [r for r in rows if r[0].startswith(family)]
    assert len({r[1] for r in fam}) == 3 and len({r[3] for r in fam}) == 1
  assert "mjx" in out and "available" in out


def test_a_library_value_error_is_shown_whole_not_as_bad_input(monkeypatch, tmp_path):
  """A ValueError from JAX or NumPy deep in a run is a bug: its traceback, not a one-line 'error:'."""
  import numpy as np
  from bench.report import build
  monkeypatch.setattr(build, "leaderboard_files", lambda *a: np.zeros(2).reshape(3))   # numpy raises
  (tmp_path / "runs").mkdir()
  with pytest.raises(ValueError, match="reshape"):
    main(["leaderboard", "--results", str(tmp_path)])


def test_run_refuses_to_start_over_a_cut_short_run_before_anything_runs(capsys, tmp_path, monkeypatch):
  """`bench run` without --resume would overwrite a family's checkpoint an hour in: refused first."""
  from bench.run import train
  from bench.measure import speed
  cut_short = tmp_path / "checkpoints" / "x.npz"
  cut_short.parent.mkdir()
  import jax.numpy as jnp
  from bench.run import checkpoint
  checkpoint.save(cut_short, {"w": jnp.zeros(2)}, [], {"chunks_done": 1, "run_id": "x"})
  monkeypatch.setattr(train, "checkpoint_path", lambda job, out, ckpt=None: cut_short)
  monkeypatch.setattr(speed, "measure_point", lambda *a: pytest.fail("measured before refusing"))
  code, err = run(["run", "--quick", "--backend", "mujoco", "--results", str(tmp_path)], capsys)
  assert code == 2 and "holds a run cut short: pass --resume" in err, err
  assert sorted(p.name for p in tmp_path.rglob("*")) == ["checkpoints", "x.npz"]


def test_a_full_study_on_a_cpu_says_so_before_it_trains(capsys, tmp_path, monkeypatch):
  """`bench run` without --quick where JAX has no GPU: a note (hours per family; --quick, --resume)
  before the first family trains; --quick gets none."""
  from bench.run import train
  monkeypatch.setattr(train, "prepare", lambda *a, **k: None)         # nothing built or compiled ahead
  monkeypatch.setattr(train, "train", lambda *a, **k: sys.exit(3))   # stop where training would start
  for quick, noted in (([], True), (["--quick"], False)):
    with pytest.raises(SystemExit):
      main(["run", "--backend", "mujoco", "--families", "reacher", "--no-speed", "--results", str(tmp_path), *quick])
    out = capsys.readouterr().out
    assert ("JAX finds no GPU here" in out and "--quick" in out and "--resume" in out) == noted, out


@pytest.mark.parametrize("extra,programs", [
    ([], [(64, ("a2c", "mtac", "distral-1col", "distral-2col")), (512, ("ppo",))]),   # ppo's own study batch
    (["--num-envs", "128"], [(128, ("a2c", "mtac", "distral-1col", "distral-2col", "ppo"))]),   # one given: all at it
    (["--quick"], [(8, ("a2c", "mtac", "distral-1col", "distral-2col", "ppo"))]),
    (["--protocol", "paper"], [(1, ("a2c", "mtac", "distral-1col", "distral-2col"))]),
    (["--algo", "ppo,a2c@n_step=5"], [(512, ("ppo",)), (64, ("a2c@n_step=5",))]),
])
def test_the_study_trains_each_algorithm_at_its_study_batch_one_program_per_batch(extra, programs, tmp_path, monkeypatch):
  """`bench run` under the parallel protocol: ppo (Algorithm.study_num_envs = 512) trains in a program
  of its own beside the paper's four at 64 envs, for the same env steps; --num-envs or --quick puts
  every algorithm at one batch, in one program."""
  from bench.run import study
  jobs = []
  monkeypatch.setattr(study, "run", lambda config, js, started=None: jobs.extend(js))
  main(["run", "--backend", "mujoco", "--families", "reacher", "--no-speed", "--results", str(tmp_path), *extra])
  assert [(j.config.num_envs, j.algos) for j in jobs] == programs
  assert len({j.config.env_steps for j in jobs}) == 1 and len({j.run_id for j in jobs}) == len(jobs)


def test_compiled_programs_are_cached_under_the_users_cache_unless_jax_is_told_otherwise(monkeypatch, tmp_path):
  from bench.__main__ import compilation_cache_dir
  monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
  monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
  assert compilation_cache_dir() == str(tmp_path / "linkarm" / "jax")
  monkeypatch.delenv("XDG_CACHE_HOME")
  monkeypatch.setenv("HOME", str(tmp_path / "home"))
  assert compilation_cache_dir() == str(tmp_path / "home" / ".cache" / "linkarm" / "jax")
  monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "mine"))
  assert compilation_cache_dir() == str(tmp_path / "mine")
  monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", "")   # JAX's own way to turn it off
  assert compilation_cache_dir() is None
  # A command turns it on, bounded, where the variable does not choose (restored after: JAX's config is global).
  import jax

  from bench.__main__ import CACHE_MAX_BYTES
  monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
  monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
  before = jax.config.jax_compilation_cache_dir, jax.config.jax_compilation_cache_max_size
  try:
    assert main(["envs"]) == 0
    assert jax.config.jax_compilation_cache_dir == str(tmp_path / "linkarm" / "jax")
    assert jax.config.jax_compilation_cache_max_size == CACHE_MAX_BYTES
  finally:
    jax.config.update("jax_compilation_cache_dir", before[0])
    jax.config.update("jax_compilation_cache_max_size", before[1])


def test_a_program_loaded_from_the_compilation_cache_is_counted(tmp_path):
  script = """
import sys
import jax
import numpy as np
for key, value in (("jax_compilation_cache_dir", sys.argv[1]), ("jax_persistent_cache_min_compile_time_secs", 0),
                   ("jax_persistent_cache_min_entry_size_bytes", 0)):
  jax.config.update(key, value)
from bench.run.train import _CacheHits
x = np.ones(3, np.float32)
with _CacheHits() as cache:
  jax.jit(lambda x: x * 2 + 1)(x).block_until_ready()   # compiled, and stored
  first = cache.hits
  jax.clear_caches()                                     # as a new process would be
  jax.jit(lambda x: x * 2 + 1)(x).block_until_ready()   # loaded
  second = cache.hits
jax.clear_caches()
jax.jit(lambda x: x * 2 + 1)(x).block_until_ready()   # loaded, no longer counted
print(first, second, cache.hits)
"""
  proc = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True, text=True, timeout=300,
                        env={**__import__("os").environ, "JAX_PLATFORMS": "cpu"})
  assert proc.returncode == 0, proc.stderr
  assert proc.stdout.split() == ["0", "1", "1"], proc.stdout
