from plan2pcd.cli import main

main()
