planner:
  no_such_key: 1
