"""The documents' code blocks run in the order a reader meets them, whatever order the suite runs in."""

import pytest


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items):
    """Put `test_code_block_runs`'s blocks back in document order, in the slots a shuffled order
    (pytest-randomly) gave them: a block may use the files the one before it wrote (docs/workflow.md:
    excite, then identify, then simulate with the identified model)."""
    slots = [i for i, item in enumerate(items) if getattr(item, "originalname", None) == "test_code_block_runs"]
    ordered = sorted((items[i] for i in slots), key=lambda item: item.callspec.indices["lang"])
    for i, item in zip(slots, ordered, strict=True):
        items[i] = item
