; Room 1 of Montezuma's Revenge. Coordinates of each place (RAM x, y; y grows upwards)
; are in sb3_prl/envs/montezuma.py; adjacency below was checked by playing with ale-py.
; Fluent :init facts are replaced by the detector's atoms at every step.
;
; Goal: an opened door, either one (STRIPS has no "or", hence (a-door-open), which
; open-door adds for both). Key (100) + one door (300) is the 400 points of the PRL
; paper's best runs; either door uses up the only key, so the game ends at the first.
(define (problem montezuma-room-1)
  (:domain montezuma)
  (:objects
    start-platform left-ledge right-ledge
    middle-ladder-bottom left-conveyor right-conveyor rope
    right-ladder-top right-ladder-bottom lower-right-floor
    lower-left-floor left-ladder-bottom left-ladder-top - place
    left-door right-door - door)
  (:init
    (at start-platform)
    (alive)
    (key-available)
    ; the key hangs above the left platform: a jump from it takes the key and lands back
    (key-place left-ladder-top)
    (respawn-place start-platform)

    ; climb the middle ladder
    (adjacent start-platform middle-ladder-bottom)
    (adjacent middle-ladder-bottom start-platform)
    ; jump right from the middle of the start platform: the player falls onto the rope
    (adjacent start-platform rope)
    ; jump across the gap onto a top ledge (and back), then walk to its door: two
    ; subgoals, since the jump is the hard part (a random policy lands on the left ledge
    ; in about 2% of its attempts from the top of the middle ladder, and from there
    ; walks to the door in about 30%)
    (adjacent start-platform left-ledge)
    (adjacent left-ledge start-platform)
    (adjacent left-ledge left-door)
    (adjacent left-door left-ledge)
    (adjacent start-platform right-ledge)
    (adjacent right-ledge start-platform)
    (adjacent right-ledge right-door)
    (adjacent right-door right-ledge)
    ; the conveyors either side of the middle ladder's foot
    (adjacent middle-ladder-bottom left-conveyor)
    (adjacent left-conveyor middle-ladder-bottom)
    (adjacent middle-ladder-bottom right-conveyor)
    (adjacent right-conveyor middle-ladder-bottom)
    ; jump between the right conveyor and the rope
    (adjacent right-conveyor rope)
    (adjacent rope right-conveyor)
    ; jump between the rope and the right platform
    (adjacent rope right-ladder-top)
    (adjacent right-ladder-top rope)
    ; the right ladder
    (adjacent right-ladder-top right-ladder-bottom)
    (adjacent right-ladder-bottom right-ladder-top)
    (adjacent right-ladder-bottom lower-right-floor)
    (adjacent lower-right-floor right-ladder-bottom)
    ; cross the skull's patrol: a jump over it, or a run behind it
    (adjacent lower-right-floor lower-left-floor)
    (adjacent lower-left-floor lower-right-floor)
    (adjacent lower-left-floor left-ladder-bottom)
    (adjacent left-ladder-bottom lower-left-floor)
    ; the left ladder
    (adjacent left-ladder-bottom left-ladder-top)
    (adjacent left-ladder-top left-ladder-bottom))
  (:goal (a-door-open)))
