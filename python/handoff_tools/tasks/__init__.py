"""The loco-manipulation tasks: scenes, the success rules, trials in-process and over LCM."""
