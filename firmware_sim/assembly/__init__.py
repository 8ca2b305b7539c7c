"""Assembly: firmware + peripherals + plant wired into boards, and boards into a hand variant."""
