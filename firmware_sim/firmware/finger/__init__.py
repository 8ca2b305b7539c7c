"""The finger board's firmware: sampling, control, protection, CAN stack, NVM."""
