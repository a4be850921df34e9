"""The layers of pyproject.toml's ``[tool.importlinter]`` hold: ``lint-imports`` (what
``make lint`` runs in CI) keeps every contract."""

from __future__ import annotations

from pathlib import Path

from importlinter import cli

ROOT = Path(__file__).resolve().parents[1]


def test_every_import_contract_is_kept(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)  # the contracts are read from the repository's pyproject.toml
    assert cli.lint_imports(no_cache=True) == 0, capsys.readouterr().out
