from cosim.entry import main

main()
