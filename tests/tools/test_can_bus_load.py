"""tests/tools/can_bus_load.py: the exact stuffed length of a frame, and the
worst-case bound it must never exceed."""
import os
import random
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import can_bus_load  # noqa: E402


class BusLoad(unittest.TestCase):
    def test_worst_case_lengths(self):
        # 44 + 8n bits, floor((34 + 8n - 1) / 4) stuff bits, 3 bits intermission
        self.assertEqual(can_bus_load.worst_case_bits(0), 55)
        self.assertEqual(can_bus_load.worst_case_bits(6), 115)
        self.assertEqual(can_bus_load.worst_case_bits(8), 135)

    def test_stuffing_by_hand(self):
        # id 0, no data, CRC 0: 34 dominant bits in a row, a (recessive) stuff
        # bit after every 5: 6 of them, 53 bits in all
        self.assertEqual(can_bus_load.crc15([0] * 19), 0)
        self.assertEqual(can_bus_load.exact_bits(0x000, b""), 34 + 6 + 13)

    def test_exact_never_exceeds_the_worst_case(self):
        seed = 402
        print("test_exact_never_exceeds_the_worst_case: seed %d" % seed)
        rng = random.Random(seed)
        below = 0
        for _ in range(20000):
            n = rng.randint(0, 8)
            data = bytes(rng.choice((0x00, 0xFF, rng.randint(0, 255))) for _ in range(n))
            can_id = rng.choice((0x000, 0x7FF, rng.randint(0, 0x7FF)))
            e, w = can_bus_load.exact_bits(can_id, data), can_bus_load.worst_case_bits(n)
            self.assertLessEqual(e, w, "id 0x%03X data %s" % (can_id, data.hex()))
            self.assertGreaterEqual(e, 44 + 8 * n + 3)
            below += e < w
        self.assertGreater(below, 10000)  # most frames stuff less than the worst case

    def test_cia402_worst_case_at_4_ms(self):
        w = can_bus_load.worst_case(0.004, 1e6)
        # SYNC 55 + 12 PDOs x 115 + 2 leader x 135 + 6 drive heartbeats x 65 + one status frame 135
        # (the master's heartbeat, CTRL_STATUS and CTRL_DIAG never share a cycle)
        self.assertEqual(w["worst_case_bits_per_cycle"], 55 + 12 * 115 + 2 * 135 + 6 * 65 + 135)
        self.assertAlmostEqual(w["shortest_cycle_s_at_50pct_worst_case"], 2 * w["worst_case_bits_per_cycle"] * 1e-6)


if __name__ == "__main__":
    unittest.main()
