"""Corruption tests use the generated `labelled_dataset_master` / `labelled_dataset` of tests/conftest.py."""
