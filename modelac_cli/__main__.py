from modelac_cli.cli.main import main

main()
