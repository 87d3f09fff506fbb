<?xml version="1.0" encoding="UTF-8"?>
<!-- Two 3.7 m lanes at 25 m/s; geometry on y = 0 is the left edge (as on the presets). -->
<edges>
    <edge id="road" from="start" to="end" priority="3" numLanes="2" speed="25.00" width="3.70" spreadType="right"/>
</edges>
