"""pidrobust tests, one folder per layer; the __init__.py files give each test module a unique name (tests.<layer>.test_x)."""
