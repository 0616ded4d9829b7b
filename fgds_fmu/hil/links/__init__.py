"""The links: protocol-neutral requests and readings (:mod:`.base`) and each protocol's two
sides over them -- CAN (:mod:`.can_links`), the Ethernet host (:mod:`.eth_links`) and the
emulated FPGA boards (:mod:`.fpga`). A link turns frames into requests and readings and
back; it neither sends nor receives (that is a transport's job).
"""
