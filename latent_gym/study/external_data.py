"""The ``external`` stage: a recording named in a spec's ``[data]`` table, entered into the plan.

Its config holds the recording's resolved path and the content fingerprint of the folder
(:func:`~latent_gym.study.fingerprints.output_fingerprint`, taken when the plan is built), so
changed data gets a new key and every stage that reads it is computed again. Its output, like the
``dataset`` stage's, holds links, not copies::

    output/episodes        -> <the recording>/episodes
    output/recording.json  {"kind", "path", "fingerprint", "episodes", "source"}

``recording.json`` puts the content fingerprint into the stage's own fingerprint (a link counts
by its target alone), and ``source`` is the import's provenance (``import.json``) where there is one.
"""

from __future__ import annotations

import json
from pathlib import Path

from latent_gym.study.cache import StageContext
from latent_gym.study.fingerprints import output_fingerprint


def run_external(context: StageContext) -> dict:
    """Check the recording still holds the bytes the plan was made from, then link it."""
    from latent_gym.data.importing import IMPORT_FILE
    from latent_gym.data.minari_io import EPISODES_DIR, read_episode_record, record_has_actions, recorded_episode_dirs

    config = context.stage.config
    path = Path(config["path"])
    now = output_fingerprint(path) if path.is_dir() else None
    if now != config["fingerprint"]:
        # The plan (and every key downstream) names the old bytes; a new plan names the new ones.
        raise ValueError(
            f"[data] {config['kind']}: {path} changed since the plan was made (fingerprint {config['fingerprint']}, "
            f"now {now or 'gone'}); run the study again to plan it with the data as it is"
        )
    episodes = recorded_episode_dirs(path)
    source_file = path / IMPORT_FILE
    source = json.loads(source_file.read_text()).get("source") if source_file.is_file() else None
    with context.staging() as folder:
        (folder / EPISODES_DIR).symlink_to(path / EPISODES_DIR, target_is_directory=True)
        record = {"kind": config["kind"], "path": str(path), "fingerprint": now, "episodes": len(episodes), "source": source}
        (folder / "recording.json").write_text(json.dumps(record, indent=1, sort_keys=True))
    labelled = sum(record_has_actions(read_episode_record(episode)) for episode in episodes)
    return {
        "episodes": len(episodes),
        "labelled": labelled,
        "fingerprint": now,
        "lossy_frames": bool(source and source.get("lossy_frames")),
    }
