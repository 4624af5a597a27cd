from __future__ import annotations

import pytest
from pydantic import BaseModel, ConfigDict

from plan2pcd.errors import ParameterError
from plan2pcd.validation import validated


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")
    count: int = 0


def test_a_pydantic_report_is_one_line_even_when_the_input_breaks_lines() -> None:
    with pytest.raises(ParameterError) as caught:
        validated(_Model, {"key\nwith a break": 1, "count": "p\nq"}, "bad: ")
    text = str(caught.value)
    assert "\n" not in text
    assert text == ("bad: count: Input should be a valid integer, unable to parse string as an integer, got "
                    "'p\\nq'; key\\nwith a break: unknown key (misspelled?)")  # fmt: skip
