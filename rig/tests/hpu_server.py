#!/usr/bin/env python3
"""An HPU as a Modbus RTU server built on pymodbus, written from the table in
drivers/hpu-registers.md (not from the Rust code), so the hisrig client is tested
against an independent Modbus stack.

Usage: hpu_server.py PORT [--baud B] [--unit ID]
Input registers 0..7: supply_pressure (1 kPa), return_pressure (1 kPa),
oil_temperature (0.1 degC, i16), alarms (bits), pump_state (0 off, 1 starting,
2 running, 3 stopping), pressure_mode (0 low, 1 high), interlock (bit 0 e-stop chain
closed, bit 1 door closed), alive_counter. Holding 0 pump_command, 1 pressure_command.
"""

import argparse
import math
import time

from pymodbus.datastore import (
    ModbusSequentialDataBlock,
    ModbusServerContext,
    ModbusSlaveContext,
)
from pymodbus.framer import FramerType
from pymodbus.server import StartSerialServer

HIGH_KPA = 16000
LOW_KPA = 5000
TAU_S = 0.1


class Hpu:
    def __init__(self):
        self.pump_on = False
        self.pump_since = 0.0
        self.mode = 1
        self.t0 = time.monotonic()

    def input_registers(self):
        now = time.monotonic()
        target = HIGH_KPA if self.mode == 1 else LOW_KPA
        if self.pump_on:
            supply = target * (1.0 - math.exp(-(now - self.pump_since) / TAU_S))
            state = 2 if supply >= 0.95 * target else 1
            ret = 300
        else:
            supply, state, ret = 0, 0, 0
        alive = int((now - self.t0) * 100) & 0xFFFF
        temp = 405  # 40.5 degC
        return [int(supply), ret, temp, 0, state, self.mode, 0b11, alive]


HPU = Hpu()


class InputBlock(ModbusSequentialDataBlock):
    """Input registers computed at each read (pymodbus passes address + 1)."""

    def validate(self, address, count=1):
        return 1 <= address and address - 1 + count <= 8

    def getValues(self, address, count=1):
        regs = HPU.input_registers()
        return regs[address - 1 : address - 1 + count]


class HoldingBlock(ModbusSequentialDataBlock):
    def validate(self, address, count=1):
        return 1 <= address and address - 1 + count <= 2

    def getValues(self, address, count=1):
        regs = [1 if HPU.pump_on else 0, HPU.mode]
        return regs[address - 1 : address - 1 + count]

    def setValues(self, address, values):
        for i, v in enumerate(values):
            a = address - 1 + i
            if a == 0:
                if v and not HPU.pump_on:
                    HPU.pump_on = True
                    HPU.pump_since = time.monotonic()
                elif not v:
                    HPU.pump_on = False
            elif a == 1:
                HPU.mode = 1 if v else 0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("port")
    p.add_argument("--baud", type=int, default=115200)
    p.add_argument("--unit", type=int, default=1)
    a = p.parse_args()
    slave = ModbusSlaveContext(
        ir=InputBlock(1, [0] * 8), hr=HoldingBlock(1, [0] * 2)
    )
    context = ModbusServerContext(slaves={a.unit: slave}, single=False)
    print(f"pymodbus HPU on {a.port} unit {a.unit}", flush=True)
    StartSerialServer(
        context=context, framer=FramerType.RTU, port=a.port, baudrate=a.baud
    )


if __name__ == "__main__":
    main()
