"""Old name of the `train` command's module, kept for callers written before issue #49's layout
(tests/algos/test_algos.py): the command is bench/cli/train.py, the run bench/run/train.py. New code
imports those (a monkeypatch must go to the module that holds the name)."""

from bench.cli.train import (add_job_arguments, add_parser, algorithm_names, config_from_args,  # noqa: F401
                             job_from_args, main, readers)
from algos.config import PARALLEL_NUM_ENVS  # noqa: F401
from bench.run.train import (CURVE_POINTS, Job, checkpoint_path, job_description,  # noqa: F401
                             refuse_to_start_over, train)
