from twin.cli import console

console()
