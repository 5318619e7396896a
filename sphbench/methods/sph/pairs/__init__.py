"""Neighbour pairs and the sums over them: cell lists and their stencil (`cells`), the pair
list with its ghost transforms (`pair_list`), the compiled pair loop with one function per
physics term (`pair_loop`), and its dense numpy reference, term by term (`reference`)."""
