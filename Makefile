# Shortcuts for the README's commands (scripts/setup.sh is the source of truth).
.PHONY: setup demo test bench docs
setup:
	bash scripts/setup.sh
demo:
	bash scripts/setup.sh demo
test:
	bash scripts/setup.sh test
bench: setup
	.venv/bin/rearrange bench env --json
	.venv/bin/rearrange bench decide --json
docs: setup
	.venv/bin/python -m mkdocs build --strict --site-dir site
