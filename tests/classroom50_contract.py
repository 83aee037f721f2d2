"""Classroom 50's result.json contract, checked as its runner checks it: the schema (with a JSON-schema validator)
and the rules a schema cannot say (every score at most its max-score, the totals the sums of the tests')."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema

SCHEMA = json.loads((Path(__file__).parent / "schemas" / "classroom50-result-v1.schema.json").read_text())


def problems(document: dict) -> list[str]:
    """Everything about document that Classroom 50 would reject (empty: it takes it)."""
    validator = jsonschema.Draft202012Validator(SCHEMA)
    found = [f"{'/'.join(map(str, error.absolute_path)) or '(top)'}: {error.message}"
             for error in validator.iter_errors(document)]
    if found:
        return found
    if document["score"] > document["max-score"]:
        found.append(f"score {document['score']} > max-score {document['max-score']}")
    for test in document["tests"]:
        if test["score"] > test["max-score"]:
            found.append(f"{test['test-name']}: score {test['score']} > max-score {test['max-score']}")
    if document["score"] != sum(test["score"] for test in document["tests"]):
        found.append("score is not the sum of the tests' scores")
    if document["max-score"] != sum(test["max-score"] for test in document["tests"]):
        found.append("max-score is not the sum of the tests' max-scores")
    return found
