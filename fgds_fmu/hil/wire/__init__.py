"""The wire layer: pure codecs of what crosses the link, nothing above them imported.

:mod:`.crc` (CRC-8/SAE-J1850 for CAN, the IEEE-1394 CRC-32 for UDP), :mod:`.can_codec`
(the frames of ``interfaces/qla_can.dbc``), :mod:`.eth_codec` (the QLA real-time blocks of
``interfaces/qla_ethernet.json``), :mod:`.fw_packet` (FireWire-over-UDP framing of the dVRK
firmware), :mod:`.sequence` (rolling sequence counters: new, duplicate, stale, lost).
"""
