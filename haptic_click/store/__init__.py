"""Persistence: every file the package writes and reads back.

* `fileio.py`: atomic writes, folder locks, writable checks, digests (standard library only);
* `checkpoint.py`: one checkpoint format (with a ``kind``) for representations and Q-networks,
  one error type (`CheckpointError`);
* `runs.py`: training-run folders and their manifest ``run.json``.

Import the modules themselves: this package imports nothing, so that `fileio` stays free of torch.
"""
