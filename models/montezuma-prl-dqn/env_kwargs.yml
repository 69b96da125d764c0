max_game_steps: 1500
max_subgoal_steps: 200
scale_ram: true
timeout_terminates: true
