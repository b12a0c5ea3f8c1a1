from mca_cli.cli import run

run()
