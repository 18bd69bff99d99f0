"""The built parser is cached on disk between processes: a cold and a warm parse agree, and a bad or
unwritable cache never stops a parse."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from sgda_spec import parser as parser_module
from sgda_spec.errors import SpecSyntaxError
from sgda_spec.source import Source
from sgda_spec.unparse import unparse

ROOT = Path(__file__).resolve().parents[2]
GOOD = (ROOT / "specs" / "intersection.spec").read_text(encoding="utf-8")
BAD = "signal x: float\nproperty p: always (x >)\n"


@pytest.fixture
def fresh(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[Path]:
    """A cache directory of the test's own, and the per-process parser forgotten before and after."""
    monkeypatch.setenv(parser_module.CACHE_DIR_VARIABLE, str(tmp_path / "cache"))
    parser_module.lark_parser.cache_clear()
    yield tmp_path / "cache"
    parser_module.lark_parser.cache_clear()


def outcome() -> tuple[list[tuple[object, ...]], str]:
    """What the parser makes of a good spec (every declaration with the spans of it and of its
    name, which equality ignores) and the error it reports for a bad one."""
    module = parser_module.parse_module(Source("intersection.spec", GOOD))
    with pytest.raises(SpecSyntaxError) as excinfo:
        parser_module.parse_module(Source("bad.spec", BAD))
    declarations = [(decl, *[(span.start, span.end) for span in (decl.span, decl.name_span) if span])
                    for decl in module.decls]
    return declarations, str(excinfo.value)


def loaded() -> bool:
    """Whether this process's parser was loaded from the cache rather than built."""
    return parser_module.lark_parser().source_path == "<deserialized>"


def test_a_warm_parse_loads_the_cached_parser_and_agrees_with_a_cold_one(fresh: Path) -> None:
    cold = outcome()
    assert not loaded()
    (cached,) = fresh.glob("parser-*.pickle")
    parser_module.lark_parser.cache_clear()  # as in a new process
    assert outcome() == cold
    assert loaded()
    assert cold[1].startswith("bad.spec:2:24: unexpected ')'") and len(cold[0]) > 5
    assert unparse(parser_module.parse_formula(Source("f", "always[0:2] (x > 1)"))) == "always[0:2] (x > 1)"
    # The grammar comes along, for tools that need it (hypothesis.extra.lark, say).
    assert parser_module.lark_parser().grammar is not None
    assert list(fresh.iterdir()) == [cached]


def test_a_torn_cache_file_is_rebuilt_and_replaced(fresh: Path) -> None:
    cold = outcome()
    (cached,) = fresh.glob("parser-*.pickle")
    whole = cached.read_bytes()
    cached.write_bytes(whole[: len(whole) // 2])
    parser_module.lark_parser.cache_clear()
    assert outcome() == cold
    assert not loaded()
    parser_module.lark_parser.cache_clear()
    assert outcome() == cold
    assert loaded()  # from the file written anew


def test_the_cache_file_is_named_by_the_grammar(fresh: Path) -> None:
    grammar = parser_module._grammar_text()
    assert parser_module._cache_file(grammar) != parser_module._cache_file(grammar + "\n// changed")
    assert parser_module._cache_file(grammar) == parser_module._cache_file(grammar)


def test_no_cache_when_disabled_or_unwritable(fresh: Path, monkeypatch: pytest.MonkeyPatch,
                                              tmp_path: Path) -> None:
    monkeypatch.setenv(parser_module.CACHE_DIR_VARIABLE, "")
    cold = outcome()
    assert not fresh.exists()
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setenv(parser_module.CACHE_DIR_VARIABLE, str(blocker / "cache"))
    parser_module.lark_parser.cache_clear()
    assert outcome() == cold
    assert not loaded()
