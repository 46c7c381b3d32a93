"""latent_gym.provenance: result files name the machine, the date and the commit."""

import re

from latent_gym.provenance import machine_description, provenance_line, source_commit


def test_the_line_names_date_machine_commit_and_the_command():
    line = provenance_line(["benchmarks/x.py", "--steps", "2", "--name", "a b"])
    assert re.match(r"Measured \d{4}-\d{2}-\d{2} \d{2}:\d{2} on \d+-core ", line)
    assert machine_description() in line and f"commit {source_commit()}:" in line
    assert line.endswith("`python benchmarks/x.py --steps 2 --name 'a b'`")  # quoted as a shell would need


def test_the_commit_is_a_short_hash_or_unknown():
    assert re.fullmatch(r"[0-9a-f]{7,}(\+changes)?|unknown", source_commit())
