"""Check that every planned run of a suite is in a results folder exactly once.

    python benchmarks/check_exactly_once.py RESULTS_DIR SUITE_NAME

Exit code 0 when each planned run id has exactly one row, 1 otherwise (after a killed
`workbench bench` and its re-run, this is the no-loss, no-duplicate check).
"""

import collections
import csv
import json
import sys


def main() -> int:
    folder, suite = sys.argv[1], sys.argv[2]
    with open(f"{folder}/suites/{suite}.json") as f:
        planned = json.load(f)["run_ids"]
    with open(f"{folder}/results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    counts = collections.Counter(r["run_id"] for r in rows if r["suite"] == suite)
    print(
        f"planned {len(planned)}, rows {len(rows)}, distinct {len(counts)}, "
        f"duplicates {sum(c - 1 for c in counts.values())}, missing {len(set(planned) - set(counts))}, "
        f"extra {len(set(counts) - set(planned))}"
    )
    return 0 if set(counts) == set(planned) and set(counts.values()) == {1} else 1


if __name__ == "__main__":
    sys.exit(main())
