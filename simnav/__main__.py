"""`python -m simnav` runs the command line."""

from simnav.cli import main

main()
